# The layers of host/, each one library whose dependencies are the only
# layers it may include (cmake/layers.cmake), bottom up:
#
#   include/quadcell  the public API (quadcell.h, measure.h, render.h)
#   core              grid and Morton keys, quadric maths, layout.h, thread pool, radix sort
#   io                readers and writers
#   pipeline          the backend interface, the clusterer, the grid search, attributes
#   backends          cpu/ (the reference), opencl/, vulkan/, and the registry above them
#   octree            octree build, cuts, the count search over cuts, measured refinement
#   collapse          quadric edge collapse to an exact count (multiphase's second phase)
#   simplify          simplify() and simplify_lods(): the drivers, stage order written once
#   stream            the chunked reader and the out-of-core driver
#   tools             generate and info
#   measure, render   Embree distance and pictures: the only layers that link Embree
#   app               the tool, public headers only
#
# quadcell_lib is the clustering library a program links (no Embree);
# quadcell_measure adds the measurement (and the octree refinement that
# uses it); quadcell_render the pictures. Tests and benchmarks link
# quadcell_internals, which also exposes every layer's headers.
include(${PROJECT_SOURCE_DIR}/cmake/layers.cmake)

add_library(qc_public INTERFACE)
target_include_directories(qc_public INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(qc_public INTERFACE Threads::Threads)

qc_layer(qc_core ROOT core DIR core
         SOURCES core/format_count.cpp core/grid.cpp core/out_of_memory.cpp core/output_file.cpp core/parallel.cpp core/quadric.cpp core/radix_sort.cpp
         PUBLIC qc_public)

file(GLOB QC_IO_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/io/*.cpp)
qc_layer(qc_io ROOT io DIR io SOURCES ${QC_IO_SOURCES}
         PUBLIC qc_public
         PRIVATE qc_core ZLIB::ZLIB BZip2::BZip2 TinyGLTF::TinyGLTF nlohmann_json::nlohmann_json)
target_compile_definitions(qc_io PRIVATE QUADCELL_VERSION="${PROJECT_VERSION}")

qc_layer(qc_pipeline ROOT pipeline DIR pipeline
         SOURCES pipeline/attributes.cpp pipeline/clusterer.cpp pipeline/grid_search.cpp
         PUBLIC qc_core)

# What every backend shares: the registry's declarations, the idle pool,
# the resident cell table, and the envelope of the device backends' cache
# entries (cache_entry.cpp, with zlib's CRC-32).
qc_layer(qc_backend_support ROOT backends DIR backends SOURCES backends/cache_entry.cpp
         PUBLIC qc_pipeline PRIVATE ZLIB::ZLIB)

file(GLOB QC_CPU_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/backends/cpu/*.cpp)
qc_layer(qc_backend_cpu ROOT cpu DIR backends/cpu SOURCES ${QC_CPU_SOURCES}
         PUBLIC qc_pipeline PRIVATE qc_backend_support)
add_subdirectory(backends/opencl)
add_subdirectory(backends/vulkan)

set(qc_device_backends)
if(TARGET qc_backend_opencl)
  list(APPEND qc_device_backends qc_backend_opencl)
endif()
if(TARGET qc_backend_vulkan)
  list(APPEND qc_device_backends qc_backend_vulkan)
endif()
add_library(qc_backends STATIC backends/registry.cpp)
target_link_libraries(qc_backends PUBLIC qc_backend_support PRIVATE qc_backend_cpu ${qc_device_backends})
if(TARGET qc_backend_opencl)
  target_compile_definitions(qc_backends PUBLIC QUADCELL_HAVE_OPENCL=1)
endif()
if(TARGET qc_backend_vulkan)
  target_compile_definitions(qc_backends PUBLIC QUADCELL_HAVE_VULKAN=1)
endif()

file(GLOB QC_OCTREE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/octree/*.cpp)
qc_layer(qc_octree ROOT octree DIR octree SOURCES ${QC_OCTREE_SOURCES} PUBLIC qc_pipeline)

# Quadric edge collapse: the second phase of multiphase simplification.
qc_layer(qc_collapse ROOT collapse DIR collapse SOURCES collapse/edge_collapse.cpp PUBLIC qc_core)

file(GLOB QC_SIMPLIFY_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/simplify/*.cpp)
qc_layer(qc_simplify ROOT simplify DIR simplify SOURCES ${QC_SIMPLIFY_SOURCES}
         PUBLIC qc_pipeline PRIVATE qc_octree qc_collapse qc_backends)
target_compile_definitions(qc_simplify PRIVATE QUADCELL_VERSION="${PROJECT_VERSION}")

file(GLOB QC_STREAM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/stream/*.cpp)
qc_layer(qc_stream ROOT stream DIR stream SOURCES ${QC_STREAM_SOURCES}
         PUBLIC qc_public PRIVATE qc_io qc_simplify qc_backends)

file(GLOB QC_TOOLS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tools/*.cpp)
qc_layer(qc_tools ROOT tools DIR tools SOURCES ${QC_TOOLS_SOURCES} PUBLIC qc_public PRIVATE qc_core)

# The clustering library: the public API's implementation, no Embree. Its
# layers link as libraries only: a program sees the public headers alone.
set(qc_clustering qc_simplify qc_stream qc_tools qc_io qc_octree qc_collapse qc_backends qc_backend_cpu
    ${qc_device_backends} qc_pipeline qc_core)
add_library(quadcell_lib INTERFACE)
target_link_libraries(quadcell_lib INTERFACE qc_public)
foreach(l ${qc_clustering})
  target_link_libraries(quadcell_lib INTERFACE $<LINK_ONLY:${l}>)
endforeach()

add_subdirectory(measure)
add_subdirectory(render)

# Every layer with its headers, for the tests and benchmarks that check the
# stages one by one.
add_library(quadcell_internals INTERFACE)
target_link_libraries(quadcell_internals INTERFACE ${qc_clustering} qc_backend_support quadcell_measure_layer
                      quadcell_render_layer quadcell_measure)

# The tool: public headers only, and its own (app/) through a root of its own.
file(GLOB QC_APP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/app/*.cpp)
add_executable(quadcell ${QC_APP_SOURCES})
set(qc_app_root ${PROJECT_BINARY_DIR}/layers/quadcell)
file(MAKE_DIRECTORY ${qc_app_root})
file(CREATE_LINK ${CMAKE_CURRENT_SOURCE_DIR}/app ${qc_app_root}/app SYMBOLIC)
target_include_directories(quadcell PRIVATE ${qc_app_root})
target_link_libraries(quadcell PRIVATE quadcell_lib quadcell_measure quadcell_render nlohmann_json::nlohmann_json CLI11::CLI11)
# build/quadcell, where ./run and the README put it.
set_target_properties(quadcell PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})

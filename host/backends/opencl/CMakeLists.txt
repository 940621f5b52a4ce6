# The OpenCL backend (qc_backend_opencl), built when an OpenCL ICD loader and
# headers are found; QUADCELL_HAVE_OPENCL (from qc_backends) tells the
# registry, the tool and the tests it is there.
find_package(OpenCL)
if(NOT OpenCL_FOUND)
  message(STATUS "quadcell: OpenCL not found; --backend opencl is not built")
  return()
endif()
message(STATUS "quadcell: OpenCL backend on (${OpenCL_LIBRARIES})")

include(${PROJECT_SOURCE_DIR}/cmake/embed_files.cmake)
# The kernels and the host/core headers they include (by file name: the host
# splices includes from these, cl_runtime.cpp), so a kernel compiles the
# reference's own layout and quadric maths.
file(GLOB QC_KERNEL_FILES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/kernels/*.cl ${PROJECT_SOURCE_DIR}/kernels/*.h)
list(SORT QC_KERNEL_FILES)
set(QC_EMBEDDED_CPP ${CMAKE_CURRENT_BINARY_DIR}/embedded_kernels.cpp)
qc_embed_files(OUTPUT ${QC_EMBEDDED_CPP} NAMESPACE qc::ocl
               FILES ${QC_KERNEL_FILES} ${PROJECT_SOURCE_DIR}/host/core/layout.h
                     ${PROJECT_SOURCE_DIR}/host/core/quadric_math.h)

qc_layer(qc_backend_opencl ROOT opencl DIR backends/opencl
         SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/cl_runtime.cpp ${CMAKE_CURRENT_SOURCE_DIR}/device_queue.cpp
                 ${CMAKE_CURRENT_SOURCE_DIR}/mesh_buffers.cpp ${CMAKE_CURRENT_SOURCE_DIR}/bin_vertices.cpp
                 ${CMAKE_CURRENT_SOURCE_DIR}/accumulate_quadrics.cpp
                 ${CMAKE_CURRENT_SOURCE_DIR}/solve_representatives.cpp
                 ${CMAKE_CURRENT_SOURCE_DIR}/remap_filter_triangles.cpp
                 ${CMAKE_CURRENT_SOURCE_DIR}/dedupe_compact.cpp ${CMAKE_CURRENT_SOURCE_DIR}/opencl_backend.cpp
                 ${QC_EMBEDDED_CPP}
         PUBLIC qc_pipeline OpenCL::OpenCL PRIVATE qc_backend_support)
target_compile_definitions(qc_backend_opencl PUBLIC CL_TARGET_OPENCL_VERSION=120)
set_property(GLOBAL PROPERTY QUADCELL_HAVE_OPENCL ON)

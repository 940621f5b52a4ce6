# quadcell_error: two-sided mesh distance (Metro-style sampling, Embree
# closest-point queries) and headless pictures (Embree ray casting, PNG).
# Debian 12: libembree-dev ships Embree 3.13 with a CMake config (target
# `embree`); libstb-dev ships stb as a compiled library (libstb.so, no
# *_IMPLEMENTATION needed) with its headers under /usr/include/stb.
find_package(embree 3 CONFIG REQUIRED)
find_path(QC_STB_INCLUDE_DIR stb/stb_image_write.h REQUIRED)
find_library(QC_STB_LIBRARY NAMES stb REQUIRED)

# The measure is part of the library: the octree's cut refinement
# (core/octree_refine.cpp) measures its candidates.
target_sources(quadcell_lib PRIVATE measure.cpp embree_scene.cpp)
target_link_libraries(quadcell_lib PRIVATE embree)
add_library(quadcell_error STATIC render.cpp)
target_include_directories(quadcell_error PUBLIC ${PROJECT_SOURCE_DIR}/host PRIVATE ${QC_STB_INCLUDE_DIR})
target_link_libraries(quadcell_error PUBLIC quadcell_lib PRIVATE embree ${QC_STB_LIBRARY} Threads::Threads)

# The measurement layer, the only one besides render that links Embree:
# two-sided mesh distance (Metro-style sampling, Embree closest-point
# queries) and the candidate measure the octree's cut refinement uses.
#
# quadcell_measure is what a program links: the layer as a library, and
# install_measure.cpp as an INTERFACE source, compiled into each program
# that links it, whose initialiser installs the candidate measure (an
# object in a static archive would only be linked if something named it).
# A program that links only quadcell_lib links no Embree and gets
# kUnsupported for the option that measures.
# Debian 12: libembree-dev ships Embree 3.13 with a CMake config (target `embree`).
find_package(embree 3 CONFIG REQUIRED)

qc_layer(quadcell_measure_layer ROOT measure DIR measure
         SOURCES measure.cpp embree_scene.cpp measured_options.cpp
         PUBLIC qc_public embree PRIVATE qc_core qc_octree)

add_library(quadcell_measure INTERFACE)
target_link_libraries(quadcell_measure INTERFACE qc_public $<LINK_ONLY:quadcell_measure_layer>)
target_sources(quadcell_measure INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/install_measure.cpp)

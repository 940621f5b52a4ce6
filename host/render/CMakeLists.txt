# Headless pictures (Embree ray casting, PNG through stb). Debian 12's
# libstb-dev ships stb as a compiled library (libstb.so, no
# *_IMPLEMENTATION needed) with its headers under /usr/include/stb.
find_path(QC_STB_INCLUDE_DIR stb/stb_image_write.h REQUIRED)
find_library(QC_STB_LIBRARY NAMES stb REQUIRED)

qc_layer(quadcell_render_layer ROOT render DIR render SOURCES render.cpp
         PUBLIC qc_public PRIVATE quadcell_measure_layer qc_core embree ${QC_STB_LIBRARY})
target_include_directories(quadcell_render_layer PRIVATE ${QC_STB_INCLUDE_DIR})

add_library(quadcell_render INTERFACE)
target_link_libraries(quadcell_render INTERFACE qc_public $<LINK_ONLY:quadcell_render_layer> quadcell_measure)

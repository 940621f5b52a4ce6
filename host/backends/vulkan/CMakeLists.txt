# The Vulkan compute backend (qc_backend_vulkan), built when a Vulkan loader,
# headers and glslangValidator are found; QUADCELL_HAVE_VULKAN (from
# qc_backends) tells the registry, the tool and the tests.
#
# Shaders: shaders/*.comp -> SPIR-V at build time (glslangValidator, Vulkan
# 1.2), embedded as byte arrays. The shared layout reaches GLSL as a header
# generated from host/core/layout.h (and host/backends/vulkan/vk_push.h, the push
# constants), so C++, OpenCL C and GLSL read one source. Each .spv depends on
# the generated headers and, through glslang's depfile, on every included
# .glsl; a shader that fails to compile fails the build with glslang's message.
find_package(Vulkan)
find_program(QC_GLSLANG glslangValidator)
if(NOT Vulkan_FOUND OR NOT QC_GLSLANG)
  message(STATUS "quadcell: Vulkan or glslangValidator not found; --backend vulkan is not built")
  return()
endif()
message(STATUS "quadcell: Vulkan backend on (${Vulkan_LIBRARIES}, ${QC_GLSLANG})")

set(QC_GLSL_DIR ${CMAKE_CURRENT_BINARY_DIR}/glsl)
set(QC_SPV_DIR ${CMAKE_CURRENT_BINARY_DIR}/spv)
file(MAKE_DIRECTORY ${QC_GLSL_DIR} ${QC_SPV_DIR})

# layout.h -> layout.glsl, vk_push.h -> vk_push.glsl
set(QC_GLSL_HEADERS)
foreach(h ${PROJECT_SOURCE_DIR}/host/core/layout.h ${CMAKE_CURRENT_SOURCE_DIR}/vk_push.h)
  get_filename_component(base ${h} NAME_WE)
  set(out ${QC_GLSL_DIR}/${base}.glsl)
  add_custom_command(
    OUTPUT ${out}
    COMMAND ${CMAKE_COMMAND} -DQC_IN=${h} -DQC_OUT=${out} -P ${CMAKE_CURRENT_SOURCE_DIR}/layout_glsl.cmake
    DEPENDS ${h} ${CMAKE_CURRENT_SOURCE_DIR}/layout_glsl.cmake
    COMMENT "Generating GLSL layout ${base}.glsl"
    VERBATIM)
  list(APPEND QC_GLSL_HEADERS ${out})
endforeach()

file(GLOB QC_SHADERS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/shaders/*.comp)
list(SORT QC_SHADERS)
set(QC_SPVS)
foreach(src ${QC_SHADERS})
  get_filename_component(name ${src} NAME_WE)
  set(spv ${QC_SPV_DIR}/${name}.spv)
  add_custom_command(
    OUTPUT ${spv}
    COMMAND ${QC_GLSLANG} -V --target-env vulkan1.2 -I${QC_GLSL_DIR} -I${PROJECT_SOURCE_DIR}/shaders
            --depfile ${spv}.d -o ${spv} ${src}
    DEPENDS ${src} ${QC_GLSL_HEADERS}
    DEPFILE ${spv}.d
    COMMENT "Compiling shader ${name}.comp to SPIR-V"
    VERBATIM)
  list(APPEND QC_SPVS ${spv})
endforeach()

include(${PROJECT_SOURCE_DIR}/cmake/embed_files.cmake)
set(QC_EMBEDDED_SPV_CPP ${CMAKE_CURRENT_BINARY_DIR}/embedded_shaders.cpp)
qc_embed_files(OUTPUT ${QC_EMBEDDED_SPV_CPP} NAMESPACE qc::vk FILES ${QC_SPVS})
qc_layer(qc_backend_vulkan ROOT vulkan DIR backends/vulkan
         SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/vk_runtime.cpp ${CMAKE_CURRENT_SOURCE_DIR}/device_buffers.cpp
                 ${CMAKE_CURRENT_SOURCE_DIR}/bin_vertices.cpp ${CMAKE_CURRENT_SOURCE_DIR}/accumulate_quadrics.cpp
                 ${CMAKE_CURRENT_SOURCE_DIR}/solve_representatives.cpp
                 ${CMAKE_CURRENT_SOURCE_DIR}/remap_filter_triangles.cpp
                 ${CMAKE_CURRENT_SOURCE_DIR}/dedupe_compact.cpp ${CMAKE_CURRENT_SOURCE_DIR}/vulkan_backend.cpp
                 ${QC_EMBEDDED_SPV_CPP}
         PUBLIC qc_pipeline
         # Headers only: the loader is opened at run time (vk_runtime.cpp), so the
         # tool runs, and says why in one line, on a machine without libvulkan.
         PRIVATE qc_backend_support Vulkan::Headers ${CMAKE_DL_LIBS})
set_property(GLOBAL PROPERTY QUADCELL_HAVE_VULKAN ON)
# Vulkan structs are written `VkFoo info{VK_STRUCTURE_TYPE_FOO};` (the rest
# zeroed), which -Wextra would flag field by field.
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/vk_runtime.cpp ${CMAKE_CURRENT_SOURCE_DIR}/device_buffers.cpp
                            PROPERTIES COMPILE_OPTIONS -Wno-missing-field-initializers)

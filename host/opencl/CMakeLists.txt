# The OpenCL backend, built when an OpenCL ICD loader and headers are found.
# Its sources compile into quadcell_lib (a separate static library would form
# a link cycle: the backend needs core, and core's make_backend needs it), and
# QUADCELL_HAVE_OPENCL tells core/backend.cpp, the tool and the tests it is there.
find_package(OpenCL)
if(NOT OpenCL_FOUND)
  message(STATUS "quadcell: OpenCL not found; --backend opencl is not built")
  return()
endif()
message(STATUS "quadcell: OpenCL backend on (${OpenCL_LIBRARIES})")

include(${PROJECT_SOURCE_DIR}/cmake/embed_files.cmake)
file(GLOB QC_KERNEL_FILES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/kernels/*.cl ${PROJECT_SOURCE_DIR}/kernels/*.h)
list(SORT QC_KERNEL_FILES)
set(QC_EMBEDDED_CPP ${CMAKE_CURRENT_BINARY_DIR}/embedded_kernels.cpp)
qc_embed_files(OUTPUT ${QC_EMBEDDED_CPP} NAMESPACE qc::ocl
               FILES ${QC_KERNEL_FILES} ${PROJECT_SOURCE_DIR}/host/core/layout.h)

# The rule lives in this directory; a target here runs it before quadcell_lib
# compiles the generated file (CMP0118 makes it visible there).
add_custom_target(quadcell_embedded_kernels DEPENDS ${QC_EMBEDDED_CPP})
add_dependencies(quadcell_lib quadcell_embedded_kernels)
target_sources(quadcell_lib PRIVATE
  ${CMAKE_CURRENT_SOURCE_DIR}/cl_runtime.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/opencl_backend.cpp
  ${QC_EMBEDDED_CPP})
target_link_libraries(quadcell_lib PUBLIC OpenCL::OpenCL)
target_compile_definitions(quadcell_lib PUBLIC QUADCELL_HAVE_OPENCL=1
                           PRIVATE CL_TARGET_OPENCL_VERSION=120)
set_property(GLOBAL PROPERTY QUADCELL_HAVE_OPENCL ON)

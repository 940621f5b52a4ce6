# The Vulkan backend's tests (label `vulkan`), built when the backend is, run
# on lavapipe with VK_LAYER_KHRONOS_validation on; any validation message
# fails the test that caused it (vulkan_guard.cpp):
#  - test_vulkan: Vulkan against the CPU reference, stage by stage and end to
#    end on tiny, bundled, shared and generated meshes (1M at several grids
#    and every representative; a mesh whose buffers pass lavapipe's 128 MiB
#    maxStorageBufferRange), and the failure paths;
#  - every pipeline test on the Vulkan backend is in test_pipeline
#    (tests/pipeline.cmake), labelled `vulkan`, with the validation layer on.
# Mesa's shader cache and quadcell's pipeline cache live in the build tree
# (QC_TEST_CACHES, tests/CMakeLists.txt).
get_property(qc_have_vulkan GLOBAL PROPERTY QUADCELL_HAVE_VULKAN)
if(qc_have_vulkan AND NOT QUADCELL_SANITIZE)
  set(QC_VULKAN_TEST_ENV "QUADCELL_VK_VALIDATION=1|${QC_TEST_CACHES}")
  function(qc_add_vulkan_test name)
    cmake_parse_arguments(T "" "PREFIX" "SOURCES;DEFINES" ${ARGN})
    add_executable(${name} ${T_SOURCES} vulkan_guard.cpp test_env.cpp)
    target_link_libraries(${name} PRIVATE qc_test_support GTest::gtest_main Eigen3::Eigen nlohmann_json::nlohmann_json)
    target_compile_definitions(${name} PRIVATE ${QC_TEST_DEFS} ${T_DEFINES} QC_TEST_ENV="${QC_VULKAN_TEST_ENV}")
    add_dependencies(${name} quadcell)
    gtest_discover_tests(${name} TEST_PREFIX "${T_PREFIX}" PROPERTIES LABELS vulkan DISCOVERY_TIMEOUT 60)
  endfunction()
  qc_add_vulkan_test(test_vulkan SOURCES vulkan_test.cpp)
  # Each binary's cases again in one process (as for OpenCL): state the
  # backend keeps between calls meets every later case's mesh.
  foreach(t test_vulkan)
    add_test(NAME ${t}.one_process COMMAND ${t})
    set_tests_properties(${t}.one_process PROPERTIES LABELS vulkan)
  endforeach()

  # 10M triangles on both backends: minutes, so `slow`.
  foreach(t VulkanAgreement.Generated10M)
    add_test(NAME ${t}.slow COMMAND test_vulkan --gtest_filter=${t})
    set_tests_properties(${t}.slow PROPERTIES LABELS "vulkan;slow"
                         ENVIRONMENT "QUADCELL_SLOW=1")
  endforeach()
endif()

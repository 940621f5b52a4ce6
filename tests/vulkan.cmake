# What only the Vulkan backend has (label `vulkan`), built when the backend
# is, run on lavapipe with VK_LAYER_KHRONOS_validation on; any validation
# message fails the test that caused it (vulkan_guard.cpp): test_vulkan
# (vulkan_test.cpp): the validation layer, no driver, start-up, lavapipe's
# limits (a mesh whose buffers pass its 128 MiB maxStorageBufferRange,
# buffers beyond the largest allocation, split dispatches) and its key
# table's regrowth. Its conformance to the reference is test_conformance
# (tests/conformance.cmake), its pipeline tests test_pipeline
# (tests/pipeline.cmake), both with label `vulkan` on its cases and the
# validation layer on.
# Mesa's shader cache and quadcell's pipeline cache live in the build tree
# (QC_TEST_CACHES, tests/CMakeLists.txt).
if(qc_have_vulkan AND NOT QUADCELL_SANITIZE)
  add_executable(test_vulkan vulkan_test.cpp vulkan_guard.cpp test_env.cpp)
  target_link_libraries(test_vulkan PRIVATE qc_test_support GTest::gtest_main Eigen3::Eigen nlohmann_json::nlohmann_json)
  target_compile_definitions(test_vulkan PRIVATE ${QC_TEST_DEFS} QC_TEST_ENV="QUADCELL_VK_VALIDATION=1|${QC_TEST_CACHES}")
  add_dependencies(test_vulkan quadcell)
  gtest_discover_tests(test_vulkan PROPERTIES LABELS vulkan DISCOVERY_TIMEOUT 60)
  # Its cases again in one process (as for OpenCL): state the backend keeps
  # between calls meets every later case's input.
  add_test(NAME test_vulkan.one_process COMMAND test_vulkan)
  set_tests_properties(test_vulkan.one_process PROPERTIES LABELS vulkan)
endif()

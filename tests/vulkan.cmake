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
  qc_add_test(test_vulkan LABELS vulkan ONE_PROCESS VULKAN_VALIDATION SOURCES vulkan_test.cpp)
endif()

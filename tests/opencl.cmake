# What only the OpenCL backend has (label `opencl`), built when the backend
# is: test_opencl (opencl_test.cpp): a prepared backend, kernel build
# failures, no platform, start-up, chunked inputs under a forced small
# largest allocation, and its dedupe forms (PoCL's basic device, the table's
# probing and epochs). Its conformance to the reference is test_conformance
# (tests/conformance.cmake), its pipeline tests test_pipeline
# (tests/pipeline.cmake), both with label `opencl` on its cases.
# PoCL's kernel cache and quadcell's program-binary cache live in the build
# tree (QC_TEST_CACHES, tests/CMakeLists.txt).
# Not run under the sanitizers: PoCL's JIT in an ASan process is out of scope.
get_property(qc_have_opencl GLOBAL PROPERTY QUADCELL_HAVE_OPENCL)
if(qc_have_opencl AND NOT QUADCELL_SANITIZE)
  add_executable(test_opencl opencl_test.cpp test_env.cpp)
  target_link_libraries(test_opencl PRIVATE qc_test_support GTest::gtest_main Eigen3::Eigen nlohmann_json::nlohmann_json)
  target_compile_definitions(test_opencl PRIVATE ${QC_TEST_DEFS} QC_TEST_ENV="${QC_TEST_CACHES}")
  add_dependencies(test_opencl quadcell)
  gtest_discover_tests(test_opencl PROPERTIES LABELS opencl DISCOVERY_TIMEOUT 60)
  # Its cases again in one process: ctest gives every case a process of its
  # own, so state the backend keeps between calls would otherwise never meet
  # the next case's input.
  add_test(NAME test_opencl.one_process COMMAND test_opencl)
  set_tests_properties(test_opencl.one_process PROPERTIES LABELS opencl)
endif()

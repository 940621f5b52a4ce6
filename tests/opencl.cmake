# The OpenCL backend's tests (label `opencl`), built when the backend is:
#  - test_opencl: OpenCL against the CPU reference, stage by stage and end
#    to end on tiny, bundled, shared and generated meshes, chunked inputs,
#    and the failure paths;
#  - every pipeline test on the OpenCL backend is in test_pipeline
#    (tests/pipeline.cmake), labelled `opencl`.
# PoCL's kernel cache and quadcell's program-binary cache live in the build
# tree (QC_TEST_CACHES, tests/CMakeLists.txt).
# Not run under the sanitizers: PoCL's JIT in an ASan process is out of scope.
get_property(qc_have_opencl GLOBAL PROPERTY QUADCELL_HAVE_OPENCL)
if(qc_have_opencl AND NOT QUADCELL_SANITIZE)
  function(qc_add_opencl_test name)
    cmake_parse_arguments(T "" "PREFIX" "SOURCES;DEFINES" ${ARGN})
    add_executable(${name} ${T_SOURCES} test_env.cpp)
    target_link_libraries(${name} PRIVATE qc_test_support GTest::gtest_main Eigen3::Eigen nlohmann_json::nlohmann_json)
    target_compile_definitions(${name} PRIVATE ${QC_TEST_DEFS} ${T_DEFINES} QC_TEST_ENV="${QC_TEST_CACHES}")
    add_dependencies(${name} quadcell)
    gtest_discover_tests(${name} TEST_PREFIX "${T_PREFIX}" PROPERTIES LABELS opencl DISCOVERY_TIMEOUT 60)
  endfunction()
  qc_add_opencl_test(test_opencl SOURCES opencl_test.cpp)
  # Each binary's cases again in one process: ctest gives every case a
  # process of its own, so state the backend keeps between calls would
  # otherwise never meet the next case's mesh.
  foreach(t test_opencl)
    add_test(NAME ${t}.one_process COMMAND ${t})
    set_tests_properties(${t}.one_process PROPERTIES LABELS opencl)
  endforeach()
endif()

# A program that links only the clustering library (quadcell_lib, no
# measurement layer): it builds and runs without Embree, simplifies, and
# gets kUnsupported for the option that measures (label cpu; asan in the
# sanitizer build).
add_executable(test_core_only core_only_test.cpp)
target_link_libraries(test_core_only PRIVATE quadcell_lib GTest::gtest_main)
target_compile_definitions(test_core_only PRIVATE QUADCELL_REPO_DATA="${PROJECT_SOURCE_DIR}/data")
if(QUADCELL_SANITIZE)
  gtest_discover_tests(test_core_only PROPERTIES LABELS asan DISCOVERY_TIMEOUT 60)
else()
  gtest_discover_tests(test_core_only PROPERTIES LABELS cpu DISCOVERY_TIMEOUT 60)
endif()

find_package(GTest REQUIRED)
find_package(Eigen3 REQUIRED NO_MODULE)
include(GoogleTest)

# Where tests find data: the bundled meshes are in the repo; the larger shared
# set beside the checkout is optional (tests over it skip with a message when
# it is absent; QUADCELL_SHARED_DATA in the environment overrides the path).
set(QC_TEST_DEFS
  QUADCELL_REPO_DATA="${PROJECT_SOURCE_DIR}/data"
  QUADCELL_TEST_DATA="${PROJECT_SOURCE_DIR}/tests/data"
  QUADCELL_SHARED_DATA_DEFAULT="${PROJECT_SOURCE_DIR}/../shared/data"
  QUADCELL_TOOL="$<TARGET_FILE:quadcell>")

# The environment every test binary sets before main, unless already set
# (test_env.cpp, with QC_TEST_ENV="NAME=value|..."): the drivers' and
# quadcell's program and pipeline caches in the build tree, so runs are
# repeatable and do not read or fill ~/.cache (any binary may start a device
# backend: the CPU pipeline tests check that asking for Vulkan works or fails
# cleanly). Not ctest's ENVIRONMENT: gtest_discover_tests does not carry a list.
file(MAKE_DIRECTORY ${CMAKE_BINARY_DIR}/vulkan-cache/mesa ${CMAKE_BINARY_DIR}/vulkan-cache/quadcell)
set(QC_TEST_CACHES
  "POCL_CACHE_DIR=${CMAKE_BINARY_DIR}/opencl-cache/pocl|QUADCELL_CL_CACHE_DIR=${CMAKE_BINARY_DIR}/opencl-cache/quadcell|MESA_SHADER_CACHE_DIR=${CMAKE_BINARY_DIR}/vulkan-cache/mesa|QUADCELL_VK_CACHE_DIR=${CMAKE_BINARY_DIR}/vulkan-cache/quadcell")

# test_support.cpp once, for every test executable (including the OpenCL and
# Vulkan ones in tests/*.cmake).
add_library(qc_test_support STATIC test_support.cpp)
target_include_directories(qc_test_support PUBLIC ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(qc_test_support PUBLIC quadcell_internals GTest::gtest PRIVATE ZLIB::ZLIB)
target_compile_definitions(qc_test_support PRIVATE ${QC_TEST_DEFS})
add_dependencies(qc_test_support quadcell)

# qc_add_test(name LABELS l1 [l2...] SOURCES a.cpp [b.cpp...])
# Each test file is its own executable so a label runs only what it names.
# In the sanitizer build every test carries the label `asan`.
function(qc_add_test name)
  cmake_parse_arguments(T "" "" "LABELS;SOURCES" ${ARGN})
  add_executable(${name} ${T_SOURCES} test_env.cpp)
  target_link_libraries(${name} PRIVATE qc_test_support GTest::gtest_main Eigen3::Eigen nlohmann_json::nlohmann_json)
  target_compile_definitions(${name} PRIVATE ${QC_TEST_DEFS} QC_TEST_ENV="${QC_TEST_CACHES}")
  add_dependencies(${name} quadcell)
  # One label per test: gtest_discover_tests drops the rest of a list
  # (its PROPERTIES are not list-safe). The sanitizer build labels all its
  # tests `asan` instead of their area.
  set(labels ${T_LABELS})
  list(GET labels 0 labels)
  if(QUADCELL_SANITIZE)
    set(labels asan)
  endif()
  gtest_discover_tests(${name} PROPERTIES LABELS "${labels}" DISCOVERY_TIMEOUT 60)
endfunction()

file(GLOB QC_TEST_LISTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
foreach(f ${QC_TEST_LISTS})
  include(${f})
endforeach()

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
# Vulkan ones in tests/*.cmake). In the sanitizer build its list of the
# backends to run (test::built_backends) is the reference alone.
add_library(qc_test_support STATIC test_support.cpp)
target_include_directories(qc_test_support PUBLIC ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(qc_test_support PUBLIC quadcell_internals GTest::gtest PRIVATE ZLIB::ZLIB)
target_compile_definitions(qc_test_support PRIVATE ${QC_TEST_DEFS})
if(QUADCELL_SANITIZE)
  target_compile_definitions(qc_test_support PRIVATE QC_TEST_CPU_ONLY)
endif()
add_dependencies(qc_test_support quadcell)

# qc_test_executable(name [VULKAN_VALIDATION] SOURCES a.cpp [b.cpp...])
# A test binary: the support library, the data paths and the caches' place
# (QC_TEST_ENV). VULKAN_VALIDATION: the validation layer on, and any message
# it gives fails the test that caused it (vulkan_guard.cpp).
function(qc_test_executable name)
  cmake_parse_arguments(T "VULKAN_VALIDATION" "" "SOURCES" ${ARGN})
  set(sources ${T_SOURCES} test_env.cpp)
  set(env "${QC_TEST_CACHES}")
  if(T_VULKAN_VALIDATION)
    list(APPEND sources vulkan_guard.cpp)
    set(env "QUADCELL_VK_VALIDATION=1|${QC_TEST_CACHES}")
  endif()
  add_executable(${name} ${sources})
  target_link_libraries(${name} PRIVATE qc_test_support GTest::gtest_main Eigen3::Eigen nlohmann_json::nlohmann_json)
  target_compile_definitions(${name} PRIVATE ${QC_TEST_DEFS} QC_TEST_ENV="${env}")
  add_dependencies(${name} quadcell)
endfunction()

# qc_add_test(name LABELS l1 [l2...] [ONE_PROCESS] [VULKAN_VALIDATION] SOURCES a.cpp [b.cpp...])
# Each test file is its own executable so a label runs only what it names.
# In the sanitizer build every test carries the label `asan`. ONE_PROCESS:
# also <name>.one_process, every case in one process (ctest gives each case
# a process of its own, so state a backend keeps between calls would
# otherwise never meet the next case's input).
function(qc_add_test name)
  cmake_parse_arguments(T "ONE_PROCESS;VULKAN_VALIDATION" "" "LABELS;SOURCES" ${ARGN})
  if(T_VULKAN_VALIDATION)
    qc_test_executable(${name} VULKAN_VALIDATION SOURCES ${T_SOURCES})
  else()
    qc_test_executable(${name} SOURCES ${T_SOURCES})
  endif()
  # One label per test: gtest_discover_tests drops the rest of a list
  # (its PROPERTIES are not list-safe). The sanitizer build labels all its
  # tests `asan` instead of their area.
  set(labels ${T_LABELS})
  list(GET labels 0 labels)
  if(QUADCELL_SANITIZE)
    set(labels asan)
  endif()
  gtest_discover_tests(${name} PROPERTIES LABELS "${labels}" DISCOVERY_TIMEOUT 60)
  if(T_ONE_PROCESS)
    add_test(NAME ${name}.one_process COMMAND ${name})
    set_tests_properties(${name}.one_process PROPERTIES LABELS "${labels}")
  endif()
endfunction()

# qc_add_backend_test(name BACKENDS b1 [b2...] SOURCES a.cpp [b.cpp...])
# One executable whose tests take the backend as their parameter and name it
# at the start of the parameter (<suite>.<test>/<backend>, or
# /<backend>_<more>), built once and run on each listed backend this build
# has: per backend, gtest_discover_tests with a filter on that name makes one
# ctest entry per test, labelled by the backend, so `ctest -L opencl` runs
# exactly the OpenCL cases. Tests that take no backend go with the first
# listed (all but the other backends' cases). Per backend also
# <name>.<backend>.one_process: all its cases in one process, since ctest
# gives every case a process of its own and state a backend keeps between
# calls would otherwise never meet the next case's mesh. Where Vulkan is
# run, the binary has the validation layer on and fails a test it reports
# on (vulkan_guard.cpp). The sanitizer build runs the reference only, its
# entries labelled asan (GPU drivers' JITs in an ASan process are out of
# scope). Names without the "# GetParam() = ..." gtest prints for a value
# (NO_PRETTY_VALUES): the parameter's name says it.
get_property(qc_have_opencl GLOBAL PROPERTY QUADCELL_HAVE_OPENCL)
get_property(qc_have_vulkan GLOBAL PROPERTY QUADCELL_HAVE_VULKAN)
function(qc_add_backend_test name)
  cmake_parse_arguments(T "" "" "BACKENDS;SOURCES" ${ARGN})
  set(run)
  foreach(b ${T_BACKENDS})
    if(b STREQUAL "cpu" OR (b STREQUAL "opencl" AND qc_have_opencl AND NOT QUADCELL_SANITIZE)
       OR (b STREQUAL "vulkan" AND qc_have_vulkan AND NOT QUADCELL_SANITIZE))
      list(APPEND run ${b})
    endif()
  endforeach()
  if(NOT run)
    return()
  endif()
  if("vulkan" IN_LIST run)
    qc_test_executable(${name} VULKAN_VALIDATION SOURCES ${T_SOURCES})
  else()
    qc_test_executable(${name} SOURCES ${T_SOURCES})
  endif()
  list(GET T_BACKENDS 0 first)
  foreach(b ${run})
    if(b STREQUAL first)
      set(others ${T_BACKENDS})
      list(REMOVE_ITEM others ${b})
      set(filter "")
      foreach(o ${others})
        list(APPEND filter "*/${o}" "*/${o}_*")
      endforeach()
      list(JOIN filter ":" filter)
      if(filter)
        set(filter "-${filter}")
      else()
        set(filter "*")
      endif()
    else()
      set(filter "*/${b}:*/${b}_*")
    endif()
    set(label ${b})
    if(QUADCELL_SANITIZE)
      set(label asan)
    endif()
    gtest_discover_tests(${name} TEST_FILTER "${filter}" NO_PRETTY_VALUES
                         PROPERTIES LABELS ${label} DISCOVERY_TIMEOUT 60)
    add_test(NAME ${name}.${b}.one_process COMMAND ${name} --gtest_filter=${filter})
    set_tests_properties(${name}.${b}.one_process PROPERTIES LABELS ${label})
  endforeach()
endfunction()

file(GLOB QC_TEST_LISTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
foreach(f ${QC_TEST_LISTS})
  include(${f})
endforeach()

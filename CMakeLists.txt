cmake_minimum_required(VERSION 3.20)
project(quadcell VERSION 0.1.0 LANGUAGES C CXX)

# Options. Backends beyond the CPU reference come in their own folders and are
# switched on here when their drivers are found.
option(QUADCELL_BUILD_TESTS "Build the GoogleTest suite" ON)
option(QUADCELL_BUILD_BENCH "Build the Google Benchmark suite" ON)
option(QUADCELL_SANITIZE "Build with AddressSanitizer and UBSan" OFF)
option(QUADCELL_FUZZ "Build libFuzzer targets (needs clang)" OFF)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

# One result on every backend needs the per-triangle float maths to round the
# same way everywhere: no FMA contraction, no fast-math (see docs/design.md, "One
# result, every backend"). No -march=native for the same reason.
add_compile_options(-Wall -Wextra -Wshadow -ffp-contract=off -fno-fast-math)

if(QUADCELL_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# Imported targets are seen by every directory: the layers in host/ name
# each other's (OpenCL, Embree) through their usage requirements.
set(CMAKE_FIND_PACKAGE_TARGETS_GLOBAL ON)
find_package(Threads REQUIRED)
find_package(ZLIB REQUIRED)
find_package(BZip2 REQUIRED)
find_package(TinyGLTF REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(nlohmann_json REQUIRED)

# --- the layers, the libraries and the tool (host/CMakeLists.txt) --------------
add_subdirectory(host)

if(QUADCELL_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(QUADCELL_BUILD_BENCH AND NOT QUADCELL_SANITIZE AND EXISTS ${PROJECT_SOURCE_DIR}/bench/CMakeLists.txt)
  add_subdirectory(bench)
endif()
if(QUADCELL_FUZZ AND EXISTS ${PROJECT_SOURCE_DIR}/fuzz/CMakeLists.txt)
  add_subdirectory(fuzz)
endif()

# quadcell_bench: Google Benchmark suite. Every .cpp here is one binary, so a
# speed claim against a peer (meshoptimizer's sloppy simplifier) is a ratio
# from one run on one machine. Both packages come from Debian
# (libbenchmark-dev, libmeshoptimizer-dev).
find_package(benchmark REQUIRED)
find_package(meshoptimizer REQUIRED)

file(GLOB QC_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(quadcell_bench ${QC_BENCH_SOURCES})
# host/ for the stage functions (cpu/stages.h) and their buffer types (core/).
target_include_directories(quadcell_bench PRIVATE ${PROJECT_SOURCE_DIR}/host)
target_link_libraries(quadcell_bench PRIVATE quadcell_lib benchmark::benchmark
                      meshoptimizer::meshoptimizer)
target_link_libraries(quadcell_bench PRIVATE quadcell_error)  # bench_measure.cpp

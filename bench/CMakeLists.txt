# quadcell_bench: Google Benchmark suite. Every .cpp here is one binary, so a
# speed claim against a peer (meshoptimizer's sloppy simplifier) is a ratio
# from one run on one machine. Both packages come from Debian
# (libbenchmark-dev, libmeshoptimizer-dev).
find_package(benchmark REQUIRED)
find_package(meshoptimizer REQUIRED)

file(GLOB QC_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(quadcell_bench ${QC_BENCH_SOURCES})
# quadcell_internals: the stage functions (cpu/stages.h), their buffer
# types, and the measurement (bench_measure.cpp).
target_link_libraries(quadcell_bench PRIVATE quadcell_internals benchmark::benchmark
                      meshoptimizer::meshoptimizer)

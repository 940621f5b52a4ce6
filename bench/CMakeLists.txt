# quadcell_bench: Google Benchmark suite. Every bench_*.cpp is part of one
# binary, so a speed claim against a peer (meshoptimizer's sloppy
# simplifier) is a ratio from one run on one machine; quadcell_vs_meshopt
# (vs_meshoptimizer.cpp) times both warm and first-call on real meshes.
find_package(benchmark REQUIRED)

# The peer of record: meshoptimizer 1.2's sources beside the checkout
# (../shared/peers/meshoptimizer, MIT), built here into a benchmark-only
# library; never linked into the library or the tool. Where they are absent,
# Debian's libmeshoptimizer-dev (0.18, about half 1.2's speed), and every
# report names which one ran.
set(QC_PEER_MESHOPT_DIR ${PROJECT_SOURCE_DIR}/../shared/peers/meshoptimizer/src
    CACHE PATH "meshoptimizer 1.2 sources for the benchmarks")
if(EXISTS ${QC_PEER_MESHOPT_DIR}/simplifier.cpp)
  file(GLOB qc_peer_sources ${QC_PEER_MESHOPT_DIR}/*.cpp)
  add_library(qc_peer_meshoptimizer STATIC ${qc_peer_sources})
  target_include_directories(qc_peer_meshoptimizer SYSTEM PUBLIC ${QC_PEER_MESHOPT_DIR})
  # As its own build does (-O3), and none of quadcell's warnings.
  target_compile_options(qc_peer_meshoptimizer PRIVATE -O3 -w)
  set(qc_peer_name "meshoptimizer 1.2 (../shared/peers)")
  target_compile_definitions(qc_peer_meshoptimizer PUBLIC "QC_PEER_MESHOPTIMIZER=\"${qc_peer_name}\"")
else()
  find_package(meshoptimizer REQUIRED)
  add_library(qc_peer_meshoptimizer INTERFACE)
  target_link_libraries(qc_peer_meshoptimizer INTERFACE meshoptimizer::meshoptimizer)
  set(qc_peer_name "meshoptimizer 0.18 (Debian, as ../shared/peers/meshoptimizer is absent)")
  target_compile_definitions(qc_peer_meshoptimizer INTERFACE "QC_PEER_MESHOPTIMIZER=\"${qc_peer_name}\"")
  message(STATUS "benchmarks: meshoptimizer 1.2 sources not found; the peer is Debian's 0.18")
endif()

file(GLOB QC_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)
add_executable(quadcell_bench ${QC_BENCH_SOURCES})
# quadcell_internals: the stage functions (cpu/stages.h), their buffer
# types, and the measurement (bench_measure.cpp).
target_link_libraries(quadcell_bench PRIVATE quadcell_internals benchmark::benchmark
                      qc_peer_meshoptimizer)

# The public API only, as a renderer calls it.
add_executable(quadcell_vs_meshopt vs_meshoptimizer.cpp)
target_link_libraries(quadcell_vs_meshopt PRIVATE quadcell_lib qc_peer_meshoptimizer)
target_compile_definitions(quadcell_vs_meshopt
                           PRIVATE QUADCELL_SHARED_DATA_DEFAULT="${PROJECT_SOURCE_DIR}/../shared/data")
# Per-stage Mtri/s on one core against a streaming read and a corner gather.
add_executable(quadcell_stage_rates stage_rates.cpp)
target_link_libraries(quadcell_stage_rates PRIVATE quadcell_lib)
target_compile_definitions(quadcell_stage_rates
                           PRIVATE QUADCELL_SHARED_DATA_DEFAULT="${PROJECT_SOURCE_DIR}/../shared/data")
# Quality: quadcell's uniform grid and --multiphase against meshoptimizer's
# edge collapse and sloppy, time and measured error (links the measurement).
add_executable(quadcell_vs_collapse vs_edge_collapse.cpp)
target_link_libraries(quadcell_vs_collapse PRIVATE quadcell_lib quadcell_measure
                      qc_peer_meshoptimizer)
target_compile_definitions(quadcell_vs_collapse
                           PRIVATE QUADCELL_SHARED_DATA_DEFAULT="${PROJECT_SOURCE_DIR}/../shared/data")

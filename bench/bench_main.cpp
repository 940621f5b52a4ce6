// The benchmark entry point: Google Benchmark's own main, plus the versions
// and thread count in the context block, so a saved JSON says what ran.
#include <benchmark/benchmark.h>
#include <meshoptimizer.h>
#include <quadcell/quadcell.h>

#include <string>
#include <thread>

#ifdef QUADCELL_HAVE_OPENCL
#include "opencl/opencl_backend.h"
#endif

int main(int argc, char** argv) {
#ifdef QUADCELL_HAVE_OPENCL
  qc::ocl::request_pocl_basic_device();  // as the tool does (small dedupes on PoCL's basic device)
#endif
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::AddCustomContext("quadcell_version", qc::version());
  benchmark::AddCustomContext("meshoptimizer_version", std::to_string(MESHOPTIMIZER_VERSION));
  benchmark::AddCustomContext("peer", QC_PEER_MESHOPTIMIZER);
  benchmark::AddCustomContext("hardware_threads",
                              std::to_string(std::thread::hardware_concurrency()));
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}

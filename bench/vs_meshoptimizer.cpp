// quadcell against meshoptimizer's clustering simplifier (meshopt_simplifySloppy),
// the peer of record for speed, on the same meshes at the same targets, warm
// and first-call, from one run of one binary:
//
//   build/bench/quadcell_vs_meshopt [--quick] [--warm N] [--cold N] [--mesh NAME]...
//                                   [--backend cpu|opencl|vulkan]
//
// warm: the median of N calls in this process (after 30 ms of untimed ones);
// cold: the first call in a fresh process (this binary run again with
// --first-call), the median of N processes. Loading or generating the mesh
// is outside every timing. quadcell runs its default path (every core) and
// --threads 1; sloppy runs on one thread, as it always does. The table gives
// quadcell's time over sloppy's (below 1: quadcell is faster). --backend
// runs quadcell on OpenCL or Vulkan instead, warm and first-call alike (the
// first call then includes the device's start-up and its buffers' first
// use; the --threads 1 column is the same path there).
//
// Not Google Benchmark: a first call needs a process of its own, and the
// ratio is the point, so both sides are timed the same way here.
#include <meshoptimizer.h>
#include <quadcell/quadcell.h>
#include <sys/wait.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "bench_meshes.h"

#ifndef QC_PEER_MESHOPTIMIZER
#define QC_PEER_MESHOPTIMIZER "meshoptimizer (unknown version)"
#endif

namespace {

using namespace qc::bench;
using Clock = std::chrono::steady_clock;

// Who is timed: quadcell's default path, quadcell on one thread, sloppy.
enum class Who { kQuadcell, kQuadcell1, kSloppy };
const char* const kWhoNames[] = {"quadcell", "quadcell-t1", "sloppy"};

// quadcell's backend (--backend; a device backend ignores the thread count).
const char* const kBackendNames[] = {"cpu", "opencl", "vulkan"};
qc::Backend g_backend = qc::Backend::kCpu;

bool parse_backend(const std::string& name) {
  for (int b = 0; b < 3; ++b)
    if (name == kBackendNames[b]) {
      g_backend = qc::Backend(b);
      return true;
    }
  return false;
}

// One call; returns milliseconds, the output triangle count in *out.
double time_call(Who who, const qc::Mesh& mesh, uint64_t target, uint64_t* out) {
  if (who == Who::kSloppy) {
    std::vector<unsigned int> dst(mesh.indices.size());
    const auto t0 = Clock::now();
    const size_t n = meshopt_simplifySloppy(dst.data(), mesh.indices.data(), mesh.indices.size(),
                                            mesh.positions.data(), mesh.vertex_count(),
                                            3 * sizeof(float), 3 * target, 1.0f, nullptr);
    const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    *out = n / 3;
    return ms;
  }
  qc::SimplifyOptions o;
  o.target_triangles = target;
  o.threads = who == Who::kQuadcell1 ? 1 : 0;
  o.backend = g_backend;
  qc::Mesh result;
  const auto t0 = Clock::now();
  const qc::Status s = qc::simplify(mesh, o, &result, nullptr);
  const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  if (!s.ok()) {
    std::fprintf(stderr, "quadcell_vs_meshopt: simplify: %s\n", s.message.c_str());
    std::exit(1);
  }
  *out = result.triangle_count();
  return ms;
}

// The first call of a fresh process: this binary with --first-call.
double first_call(const std::string& self, Who who, const std::string& source, uint64_t target) {
  const std::string cmd = "\"" + self + "\" --first-call " + kWhoNames[int(who)] + " \"" + source +
                          "\" " + std::to_string(target) + " " + kBackendNames[int(g_backend)];
  FILE* p = ::popen(cmd.c_str(), "r");
  double ms = -1.0;
  if (!p || std::fscanf(p, "%lf", &ms) != 1) ms = -1.0;
  if (p && ::pclose(p) != 0) ms = -1.0;
  return ms;
}

std::string fmt(double ms) {
  char b[32];
  std::snprintf(b, sizeof b, ms < 10 ? "%.2f" : ms < 100 ? "%.1f" : "%.0f", ms);
  return b;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> args(argv + 1, argv + argc);
  if (args.size() == 5 && args[0] == "--first-call") {
    if (!parse_backend(args[4])) return 2;
    Who who = Who::kQuadcell;
    for (int w = 0; w < 3; ++w)
      if (args[1] == kWhoNames[w]) who = Who(w);
    qc::Mesh mesh;
    std::string error;
    if (!load(args[2], &mesh, &error)) {
      std::fprintf(stderr, "quadcell_vs_meshopt: %s\n", error.c_str());
      return 1;
    }
    uint64_t out = 0;
    std::printf("%.4f\n", time_call(who, mesh, std::stoull(args[3]), &out));
    return 0;
  }
  int warm_runs = 7, cold_runs = 3;
  bool quick = false;
  std::vector<std::string> only;
  for (size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--quick") {
      quick = true;
    } else if (args[i] == "--warm" && i + 1 < args.size()) {
      warm_runs = std::max(1, std::atoi(args[++i].c_str()));
    } else if (args[i] == "--cold" && i + 1 < args.size()) {
      cold_runs = std::max(0, std::atoi(args[++i].c_str()));
    } else if (args[i] == "--mesh" && i + 1 < args.size()) {
      only.push_back(args[++i]);
    } else if (args[i] == "--backend" && i + 1 < args.size() && parse_backend(args[i + 1])) {
      ++i;
    } else {
      std::fprintf(stderr,
                   "usage: quadcell_vs_meshopt [--quick] [--warm N] [--cold N] [--mesh NAME]... "
                   "[--backend cpu|opencl|vulkan]\n");
      return 2;
    }
  }

  // The shared real meshes of 50k triangles and more, then generated 1M and
  // 10M (--quick: 1M only).
  const std::vector<std::string> sources = renderer_sources(quick);

  const std::string self = std::filesystem::read_symlink("/proc/self/exe").string();
  std::printf("peer: %s\n", QC_PEER_MESHOPTIMIZER);
  std::printf("quadcell backend: %s\n", kBackendNames[int(g_backend)]);
  std::printf(
      "warm: median of %d calls in one process, after 30 ms of untimed calls; cold: first call, "
      "median of %d processes\n",
      warm_runs, cold_runs);
  std::printf("ratio: quadcell time / sloppy time (below 1: quadcell faster)\n\n");
  std::printf(
      "| mesh | triangles | target | sloppy warm / cold ms | quadcell warm / cold ms | ratio warm "
      "/ cold | quadcell -t1 warm ms | ratio | output quadcell / sloppy |\n");
  std::printf("|---|---:|---:|---:|---:|---:|---:|---:|---:|\n");
  for (const std::string& source : sources) {
    const std::string name = display_name(source);
    if (!picked(name, only)) continue;
    qc::Mesh mesh;
    std::string error;
    if (!load(source, &mesh, &error)) {
      std::fprintf(stderr, "quadcell_vs_meshopt: %s\n", error.c_str());
      return 1;
    }
    if (mesh.triangle_count() < 50000) continue;
    for (double fraction : {0.01, 0.05}) {
      const uint64_t target = uint64_t(double(mesh.triangle_count()) * fraction);
      double warm[3], cold[3];
      uint64_t out[3] = {0, 0, 0};
      for (int w = 0; w < 3; ++w) {
        // Untimed calls first, for 30 ms at least: caches, pages, and the
        // pool's second thread, whose core may have idled through sloppy's
        // runs and the cold processes (a VM's idle vCPU runs slowly for
        // tens of milliseconds after it wakes).
        const auto warm_up = std::chrono::steady_clock::now();
        do {
          (void)time_call(Who(w), mesh, target, &out[w]);
        } while (std::chrono::steady_clock::now() - warm_up < std::chrono::milliseconds(30));
        std::vector<double> t;
        for (int r = 0; r < warm_runs; ++r) t.push_back(time_call(Who(w), mesh, target, &out[w]));
        warm[w] = median(t);
        std::vector<double> c;
        if (w != int(Who::kQuadcell1))
          for (int r = 0; r < cold_runs; ++r) c.push_back(first_call(self, Who(w), source, target));
        cold[w] = median(c);
      }
      const double s = warm[2], sc = cold[2];
      std::printf("| %s | %s | %.0f%% | %s / %s | %s / %s | %.2f / %.2f | %s | %.2f | %s / %s |\n",
                  name.c_str(), qc::format_count(mesh.triangle_count()).c_str(), fraction * 100,
                  fmt(s).c_str(), fmt(sc).c_str(), fmt(warm[0]).c_str(), fmt(cold[0]).c_str(),
                  warm[0] / s, sc > 0 ? cold[0] / sc : 0.0, fmt(warm[1]).c_str(), warm[1] / s,
                  qc::format_count(out[0]).c_str(), qc::format_count(out[2]).c_str());
      std::fflush(stdout);
    }
  }
  return 0;
}

// Where a renderer-sized simplification spends its time, stage by stage, on
// one core, against what the memory system allows on the same bytes:
//
//   build/bench/quadcell_stage_rates [--quick] [--calls N] [--mesh NAME]...
//
// For each mesh (bench_meshes.h) and target (1% and 5%): the median over N
// warm calls (after a third as many untimed ones) of each stage's time in
// SimplifyStats, with --threads 1, as input triangles per second (Mtri/s
// per core). Two baselines read the same mesh on one core: "read" streams
// its positions and indices once (every byte in order, the least a pass
// over the input can cost), and "gather" reads each triangle's three corner
// positions through its indices (the access pattern of a triangle stage,
// without its arithmetic). A stage near "gather" is bound by memory; one far
// below it, by its own arithmetic.
#include <quadcell/quadcell.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <string>
#include <vector>

#include "bench_meshes.h"

namespace {

using namespace qc::bench;
using Clock = std::chrono::steady_clock;

// The stages in pipeline order, as SimplifyStats names them.
const char* const kStages[] = {"bounds",
                               "choose_grid",
                               "bin_vertices",
                               "accumulate_quadrics",
                               "solve_representatives",
                               "remap_filter_triangles",
                               "dedupe_compact",
                               "output"};

volatile uint64_t g_sink;  // keeps the baselines' sums alive

// Every 32-bit word of positions and indices, in order.
double read_seconds(const qc::Mesh& m) {
  const auto t0 = Clock::now();
  uint64_t s = 0;
  const uint32_t* w = reinterpret_cast<const uint32_t*>(m.positions.data());
  for (size_t i = 0; i < m.positions.size(); ++i) s += w[i];
  for (const uint32_t i : m.indices) s += i;
  g_sink = s;
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// Each triangle's corner positions through its indices.
double gather_seconds(const qc::Mesh& m) {
  const auto t0 = Clock::now();
  uint64_t s = 0;
  const uint32_t* w = reinterpret_cast<const uint32_t*>(m.positions.data());
  for (size_t k = 0; k < m.indices.size(); ++k) {
    const uint32_t* p = w + 3 * size_t(m.indices[k]);
    s += p[0] ^ p[1] ^ p[2];
  }
  g_sink = s;
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

template <class F>
double median_of(int n, F&& f) {
  std::vector<double> t;
  for (int i = 0; i < n; ++i) t.push_back(f());
  return median(t);
}

}  // namespace

int main(int argc, char** argv) {
  MeshArgs args;
  args.count = 15;
  if (!parse_mesh_args(argc, argv, "quadcell_stage_rates", "--calls", &args)) return 2;
  const int calls = args.count;
  const bool quick = args.quick;
  const std::vector<std::string>& only = args.only;
  std::printf("one thread; Mtri/s = input triangles per second of each stage, median of %d calls\n",
              calls);
  std::printf(
      "read: positions and indices streamed once; gather: corners read through indices\n\n");
  std::printf("| mesh | target | read | gather |");
  for (const char* st : kStages) std::printf(" %s |", st);
  std::printf(" whole call (ms) |\n|---|---:|---:|---:|");
  for (size_t i = 0; i < std::size(kStages); ++i) std::printf("---:|");
  std::printf("---:|\n");
  for (const std::string& source : renderer_sources(quick)) {
    const std::string name = display_name(source);
    if (!picked(name, only)) continue;
    qc::Mesh mesh;
    std::string error;
    if (!load(source, &mesh, &error)) {
      std::fprintf(stderr, "quadcell_stage_rates: %s\n", error.c_str());
      return 1;
    }
    const double mtri = double(mesh.triangle_count()) / 1e6;
    const double read = median_of(calls, [&] { return read_seconds(mesh); });
    const double gather = median_of(calls, [&] { return gather_seconds(mesh); });
    for (double fraction : {0.01, 0.05}) {
      std::map<std::string, std::vector<double>> seconds;
      for (int r = 0; r < calls + calls / 3; ++r) {
        qc::SimplifyOptions o;
        o.ratio = fraction;
        o.threads = 1;
        qc::Mesh out;
        qc::SimplifyStats st;
        if (const qc::Status s = qc::simplify(mesh, o, &out, &st); !s.ok()) {
          std::fprintf(stderr, "quadcell_stage_rates: %s: %s\n", name.c_str(), s.message.c_str());
          return 1;
        }
        if (r < calls / 3) continue;  // untimed: caches and pages
        for (const qc::StageTime& t : st.stage_times) seconds[t.stage].push_back(t.seconds);
        seconds["total"].push_back(st.total_seconds);
      }
      std::printf("| %s | %.0f%% | %.0f | %.0f |", name.c_str(), fraction * 100, mtri / read,
                  mtri / gather);
      for (const char* stage : kStages) {
        const double t = median(seconds[stage]);
        if (t > 0)
          std::printf(" %.0f |", mtri / t);
        else
          std::printf(" - |");
      }
      std::printf(" %.2f |\n", 1e3 * median(seconds["total"]));
    }
  }
  return 0;
}

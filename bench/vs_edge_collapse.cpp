// quadcell's quality modes against meshoptimizer's edge collapse
// (meshopt_simplify), the peer of record for quality, and its sloppy
// clustering, on the same meshes at the same targets, from one run:
//
//   build/bench/quadcell_vs_collapse [--quick] [--warm N] [--mesh NAME]...
//
// For each mesh (bench_meshes.h) and target (1% and 5%): each method's
// warm time (median of N calls in this process, the call alone) and the
// two-sided distance of its result to the input (qc::measure_distance with
// its default sampling: max and mean, % of the bounding-box diagonal). The
// methods: meshopt_simplify (no error limit, one thread), sloppy, quadcell's
// uniform grid and quadcell --multiphase (both cores).
#include <meshoptimizer.h>
#include <quadcell/measure.h>
#include <quadcell/quadcell.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "bench_meshes.h"

#ifndef QC_PEER_MESHOPTIMIZER
#define QC_PEER_MESHOPTIMIZER "meshoptimizer (unknown version)"
#endif

namespace {

using namespace qc::bench;
using Clock = std::chrono::steady_clock;

enum class Method { kCollapse, kSloppy, kUniform, kMultiphase };
const char* const kMethodNames[] = {"meshopt_simplify", "meshopt_simplifySloppy",
                                    "quadcell uniform", "quadcell --multiphase"};

// One call into *result (positions shared with the input for the peers, so
// unused vertices stay: the distance is to the triangles only); milliseconds.
double run(Method m, const qc::Mesh& mesh, uint64_t target, qc::Mesh* result) {
  const auto t0 = Clock::now();
  if (m == Method::kCollapse || m == Method::kSloppy) {
    std::vector<unsigned int> dst(mesh.indices.size());
    const size_t n =
        m == Method::kCollapse
            ? meshopt_simplify(dst.data(), mesh.indices.data(), mesh.indices.size(),
                               mesh.positions.data(), mesh.vertex_count(), 3 * sizeof(float),
                               3 * target, 1.0f, 0, nullptr)
            : meshopt_simplifySloppy(dst.data(), mesh.indices.data(), mesh.indices.size(),
                                     mesh.positions.data(), mesh.vertex_count(), 3 * sizeof(float),
                                     3 * target, 1.0f, nullptr);
    const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    dst.resize(n);
    result->positions = mesh.positions;
    result->indices = std::move(dst);
    return ms;
  }
  qc::SimplifyOptions o;
  o.target_triangles = target;
  o.multiphase = m == Method::kMultiphase;
  o.keep_attributes = false;
  const qc::Status s = qc::simplify(mesh, o, result, nullptr);
  const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  if (!s.ok()) {
    std::fprintf(stderr, "quadcell_vs_collapse: simplify: %s\n", s.message.c_str());
    std::exit(1);
  }
  return ms;
}

}  // namespace

int main(int argc, char** argv) {
  MeshArgs args;
  args.count = 5;
  if (!parse_mesh_args(argc, argv, "quadcell_vs_collapse", "--warm", &args)) return 2;
  const int warm_runs = args.count;
  const bool quick = args.quick;
  const std::vector<std::string>& only = args.only;
  std::printf("peer: %s\n", QC_PEER_MESHOPTIMIZER);
  std::printf(
      "time: median of %d warm calls; error: two-sided distance to the input, %% of the "
      "bbox diagonal (max / mean)\n\n",
      warm_runs);
  std::printf("| mesh | target | method | triangles | ms | max %% | mean %% |\n");
  std::printf("|---|---:|---|---:|---:|---:|---:|\n");
  for (const std::string& source : renderer_sources(quick)) {
    const std::string name = display_name(source);
    if (!picked(name, only)) continue;
    qc::Mesh mesh;
    std::string error;
    if (!load(source, &mesh, &error)) {
      std::fprintf(stderr, "quadcell_vs_collapse: %s\n", error.c_str());
      return 1;
    }
    for (double fraction : {0.01, 0.05}) {
      const uint64_t target = uint64_t(double(mesh.triangle_count()) * fraction);
      for (int m = 0; m < 4; ++m) {
        qc::Mesh result;
        (void)run(Method(m), mesh, target, &result);  // untimed: caches and pages
        std::vector<double> t;
        for (int r = 0; r < warm_runs; ++r) t.push_back(run(Method(m), mesh, target, &result));
        qc::MeasureReport report;
        const qc::Status s = qc::measure_distance(mesh, result, {}, &report);
        if (!s.ok()) {
          std::fprintf(stderr, "quadcell_vs_collapse: measure: %s\n", s.message.c_str());
          return 1;
        }
        std::printf("| %s | %.0f%% | %s | %s | %.2f | %.3f | %.4f |\n", name.c_str(),
                    fraction * 100, kMethodNames[m],
                    qc::format_count(result.triangle_count()).c_str(), median(t),
                    100 * report.relative(report.combined.max),
                    100 * report.relative(report.combined.mean));
      }
    }
  }
  return 0;
}

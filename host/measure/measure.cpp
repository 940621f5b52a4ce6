// Two-sided mesh distance by sampling and Embree closest-point queries.
//
// Work is cut into fixed chunks of vertices, edges and faces (independent
// of the thread count); each chunk writes its own slice of the outputs and
// its own partial sums, which are reduced in chunk order. Sample positions
// come from a hash of (seed, direction, item, sample), so the report is
// bit-identical on any number of threads.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <string>

#include "core/out_of_memory.h"
#include "core/parallel.h"
#include "core/radix_sort.h"
#include "measure/embree_scene.h"
#include "measure/sample_plan.h"

namespace qc {

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

constexpr double kEdgeShare = 0.2;  // of the non-vertex samples; the rest go on faces
// Per direction: the face distances are kept for the percentiles (4 bytes
// each), so this bounds memory at about 1 GiB per direction.
constexpr uint64_t kMaxSamples = uint64_t(1) << 28;
// Work units: vertices, or edge / face samples (not edges or faces: a few
// large faces of a coarse mesh can hold millions of samples, which must
// still spread over the threads).
constexpr size_t kVertexChunk = 8192, kSampleChunk = 16384;

uint64_t splitmix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

// Two uniforms in [0, 1) for sample k of item `item` in stream `stream`.
void uniforms(uint64_t seed, uint64_t stream, uint64_t item, uint64_t k, double* u1, double* u2) {
  const uint64_t h =
      splitmix64(splitmix64(splitmix64(seed ^ (stream * 0xD1B54A32D192ED03ull)) + item) + k);
  *u1 = double(h >> 32) * 0x1p-32;
  *u2 = double(h & 0xFFFFFFFFull) * 0x1p-32;
}

double triangle_area(const float* P, const uint32_t* tri) {
  const float *a = P + 3 * size_t(tri[0]), *b = P + 3 * size_t(tri[1]), *c = P + 3 * size_t(tri[2]);
  if (degenerate_triangle(a, b, c)) return 0.0;
  double e1[3], e2[3];
  for (int k = 0; k < 3; ++k) {
    e1[k] = double(b[k]) - a[k];
    e2[k] = double(c[k]) - a[k];
  }
  const double n0 = e1[1] * e2[2] - e1[2] * e2[1], n1 = e1[2] * e2[0] - e1[0] * e2[2],
               n2 = e1[0] * e2[1] - e1[1] * e2[0];
  return 0.5 * std::sqrt(n0 * n0 + n1 * n1 + n2 * n2);
}

// Stratified counts: item i gets floor(N c_i) - floor(N c_{i-1}) samples,
// where c is the normalised running weight, so the total is exactly N and
// every item is within one sample of its share.
std::vector<uint64_t> stratified_offsets(const std::vector<double>& weights, uint64_t n) {
  std::vector<uint64_t> offset(weights.size() + 1, 0);
  double total = 0.0;
  for (double w : weights) total += w;
  double running = 0.0;
  for (size_t i = 0; i < weights.size(); ++i) {
    running += weights[i];
    offset[i + 1] =
        total > 0 ? std::min<uint64_t>(n, uint64_t(std::floor(double(n) * (running / total)))) : 0;
    offset[i + 1] = std::max(offset[i + 1], offset[i]);
  }
  if (total > 0) offset.back() = n;
  return offset;
}

// Where the samples of one mesh go.
struct SamplePlan {
  MeshView mesh;
  std::vector<uint32_t> vertices;     // referenced vertices, ascending
  std::vector<uint64_t> edges;        // unique undirected edges: lo << 32 | hi, ascending
  std::vector<uint64_t> edge_offset;  // edge i owns samples [edge_offset[i], edge_offset[i+1])
  std::vector<uint64_t> face_offset;  // face i owns face samples [face_offset[i], face_offset[i+1])
  uint64_t edge_samples() const { return edge_offset.empty() ? 0 : edge_offset.back(); }
  uint64_t face_samples() const { return face_offset.empty() ? 0 : face_offset.back(); }
};

Status plan_samples(const MeshView& m, uint64_t n, uint32_t vertex_stride, SamplePlan* plan) {
  plan->mesh = m;
  std::vector<uint8_t> used(m.vertex_count, 0);
  for (size_t i = 0; i < 3 * m.triangle_count; ++i) used[m.indices[i]] = 1;
  for (size_t v = 0; v < m.vertex_count; ++v) {
    if (!used[v]) continue;
    for (int k = 0; k < 3; ++k)
      if (!std::isfinite(m.positions[3 * v + k]))
        return Status::error(StatusCode::kInvalidArgument,
                             "vertex " + std::to_string(v) + ": coordinate is not finite");
    if (v % vertex_stride == 0) plan->vertices.push_back(uint32_t(v));
  }

  // Unique edges, sorted by key (radix: 3 keys per triangle, 64-bit).
  std::vector<uint64_t> keys, sk;
  std::vector<uint32_t> payload, sp;
  keys.reserve(3 * m.triangle_count);
  for (size_t t = 0; t < m.triangle_count; ++t)
    for (int k = 0; k < 3; ++k) {
      uint64_t a = m.indices[3 * t + k], b = m.indices[3 * t + (k + 1) % 3];
      if (a == b) continue;
      if (a > b) std::swap(a, b);
      keys.push_back(a << 32 | b);
    }
  payload.assign(keys.size(), 0);
  radix_sort_pairs(keys, payload, sk, sp);
  keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
  plan->edges = std::move(keys);

  const uint64_t n_edge = uint64_t(std::llround(double(n) * kEdgeShare));
  std::vector<double> w(plan->edges.size());
  for (size_t e = 0; e < plan->edges.size(); ++e) {
    const float* a = m.positions + 3 * (plan->edges[e] >> 32);
    const float* b = m.positions + 3 * (plan->edges[e] & 0xFFFFFFFFu);
    const double dx = double(b[0]) - a[0], dy = double(b[1]) - a[1], dz = double(b[2]) - a[2];
    w[e] = std::sqrt(dx * dx + dy * dy + dz * dz);
  }
  plan->edge_offset = stratified_offsets(w, n_edge);
  w.resize(m.triangle_count);
  for (size_t t = 0; t < m.triangle_count; ++t)
    w[t] = triangle_area(m.positions, m.indices + 3 * t);
  plan->face_offset = stratified_offsets(w, n - n_edge);
  return Status::success();
}

// One direction: the samples of `plan` against `scene`.
struct Direction {
  const SamplePlan* plan;
  const EmbreeScene* scene;
  uint64_t stream;                 // seeds this direction's samples apart from the other's
  std::vector<float> vertex_dist;  // per entry of plan->vertices
  float* face_dist;                // per face sample (a slice of the pooled array)
};

struct Partial {
  double max = 0.0, sum = 0.0, sum2 = 0.0;
};

struct Task {
  int direction;
  int kind;             // 0 vertices, 1 edge samples, 2 face samples
  uint64_t begin, end;  // entries of plan->vertices, or global sample indices
};

// The item (edge or face) owning sample s: offset[item] <= s < offset[item + 1].
size_t owner(const std::vector<uint64_t>& offset, uint64_t s) {
  return size_t(std::upper_bound(offset.begin(), offset.end(), s) - offset.begin()) - 1;
}

// Queries a sequence of points; each answer bounds the next query (samples
// of neighbouring items are close), which prunes most of Embree's traversal.
class Querier {
 public:
  explicit Querier(const EmbreeScene* scene) : scene_(scene) {}
  double distance(const double p[3]) {
    const float q[3] = {float(p[0]), float(p[1]), float(p[2])};
    float bound = std::numeric_limits<float>::infinity();
    if (have_last_) {
      const double dx = double(q[0]) - last_.point[0], dy = double(q[1]) - last_.point[1],
                   dz = double(q[2]) - last_.point[2];
      bound = float(std::sqrt(dx * dx + dy * dy + dz * dz));
    }
    have_last_ = scene_->closest_point(q, bound, &last_);
    return have_last_ ? last_.distance : 0.0;
  }

 private:
  const EmbreeScene* scene_;
  EmbreeScene::Closest last_;
  bool have_last_ = false;
};

void run_task(const Task& task, uint64_t seed, std::vector<Direction>& dirs, Partial* out) {
  Direction& d = dirs[size_t(task.direction)];
  const MeshView& m = d.plan->mesh;
  const float* P = m.positions;
  Querier querier(d.scene);
  Partial r;
  auto add_max = [&](double x) { r.max = std::max(r.max, x); };
  if (task.kind == 0) {
    for (size_t i = task.begin; i < task.end; ++i) {
      const float* v = P + 3 * size_t(d.plan->vertices[i]);
      const double p[3] = {v[0], v[1], v[2]};
      const double dist = querier.distance(p);
      d.vertex_dist[i] = float(dist);
      add_max(dist);
    }
  } else if (task.kind == 1) {
    const std::vector<uint64_t>& offset = d.plan->edge_offset;
    size_t e = owner(offset, task.begin);
    for (uint64_t i = task.begin; i < task.end; ++i) {
      while (offset[e + 1] <= i) ++e;
      const uint64_t k = i - offset[e], n = offset[e + 1] - offset[e];
      const float* a = P + 3 * (d.plan->edges[e] >> 32);
      const float* b = P + 3 * (d.plan->edges[e] & 0xFFFFFFFFu);
      double u1, u2;
      uniforms(seed, 2 * d.stream, e, k, &u1, &u2);
      const double t = (double(k) + u1) / double(n);  // stratified along the edge
      const double p[3] = {a[0] + t * (double(b[0]) - a[0]), a[1] + t * (double(b[1]) - a[1]),
                           a[2] + t * (double(b[2]) - a[2])};
      add_max(querier.distance(p));
    }
  } else {
    const std::vector<uint64_t>& offset = d.plan->face_offset;
    size_t f = owner(offset, task.begin);
    for (uint64_t i = task.begin; i < task.end; ++i) {
      while (offset[f + 1] <= i) ++f;
      const uint64_t k = i - offset[f];
      const uint32_t* tri = m.indices + 3 * f;
      const float *a = P + 3 * size_t(tri[0]), *b = P + 3 * size_t(tri[1]),
                  *c = P + 3 * size_t(tri[2]);
      double u1, u2;
      uniforms(seed, 2 * d.stream + 1, f, k, &u1, &u2);
      // Uniform by area: (1 - sqrt u1, sqrt u1 (1 - u2), sqrt u1 u2).
      const double sq = std::sqrt(u1);
      const double wa = 1.0 - sq, wb = sq * (1.0 - u2), wc = sq * u2;
      const double p[3] = {wa * a[0] + wb * b[0] + wc * c[0], wa * a[1] + wb * b[1] + wc * c[1],
                           wa * a[2] + wb * b[2] + wc * c[2]};
      const double dist = querier.distance(p);
      d.face_dist[i] = float(dist);
      add_max(dist);
      r.sum += dist;
      r.sum2 += dist * dist;
    }
  }
  *out = r;
}

// Nearest-rank percentiles of v (reordered) at 50, 95 and 99%.
void percentiles(float* first, float* last, DistanceStats* s) {
  const size_t n = size_t(last - first);
  if (n == 0) return;
  auto rank = [n](double q) {  // the ceil(q n)-th smallest, 1-based
    const size_t k = size_t(std::ceil(q * double(n)));
    return std::min(n - 1, k == 0 ? 0 : k - 1);
  };
  const size_t k50 = rank(0.50), k95 = rank(0.95), k99 = rank(0.99);
  std::nth_element(first, first + k50, last);
  s->p50 = first[k50];
  std::nth_element(first + k50, first + k95, last);
  s->p95 = first[k95];
  std::nth_element(first + k95, first + k99, last);
  s->p99 = first[k99];
}

void bounding_diagonal(const MeshView& m, double* diag) {
  double lo[3] = {std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(),
                  std::numeric_limits<double>::infinity()};
  double hi[3] = {-lo[0], -lo[1], -lo[2]};
  for (size_t t = 0; t < 3 * m.triangle_count; ++t) {
    const float* v = m.positions + 3 * size_t(m.indices[t]);
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::min(lo[k], double(v[k]));
      hi[k] = std::max(hi[k], double(v[k]));
    }
  }
  double d2 = 0.0;
  for (int k = 0; k < 3; ++k) d2 += hi[k] > lo[k] ? (hi[k] - lo[k]) * (hi[k] - lo[k]) : 0.0;
  *diag = std::sqrt(d2);
}

}  // namespace

void error_color(double t, float rgb[3]) {
  // Viridis at nine evenly spaced stops (matplotlib's table), linearly
  // interpolated.
  static const float kStops[9][3] = {{0x44, 0x01, 0x54}, {0x47, 0x2d, 0x7b}, {0x3b, 0x52, 0x8b},
                                     {0x2c, 0x72, 0x8e}, {0x21, 0x91, 0x8c}, {0x28, 0xae, 0x80},
                                     {0x5e, 0xc9, 0x62}, {0xad, 0xdc, 0x30}, {0xfd, 0xe7, 0x25}};
  if (!(t > 0.0)) t = 0.0;  // NaN too
  if (t > 1.0) t = 1.0;
  const double x = t * 8.0;
  const int i = std::min(7, int(x));
  const double f = x - i;
  for (int k = 0; k < 3; ++k)
    rgb[k] = float((kStops[i][k] * (1.0 - f) + kStops[i + 1][k] * f) / 255.0);
}

Status measure_distance(const MeshView& a, const MeshView& b, const MeasureOptions& options,
                        MeasureReport* report) {
  return guard_out_of_memory([&]() -> Status {
    StageLabel stage("measuring the error");
    const auto t0 = Clock::now();
    if (!report) return Status::error(StatusCode::kInvalidArgument, "measure: report is null");
    // Each scene is built once and queried by every thread.
    std::unique_ptr<EmbreeScene> scene_a, scene_b;
    if (Status s = EmbreeScene::build(a, &scene_a); !s.ok())
      return Status::error(s.code, "A: " + s.message);
    if (Status s = EmbreeScene::build(b, &scene_b); !s.ok())
      return Status::error(s.code, "B: " + s.message);
    const double scene_s = since(t0);
    Status s = detail::measure_with_scenes(a, *scene_a, b, *scene_b, options, report);
    report->scene_seconds = scene_s;
    report->seconds = since(t0);
    return s;
  });
}

struct detail::SamplePlanCache::Data {
  SamplePlan plan;
  const float* positions = nullptr;
  const uint32_t* indices = nullptr;
  size_t vertex_count = 0, triangle_count = 0;
  uint64_t n = 0;
  uint32_t stride = 0;
};
detail::SamplePlanCache::SamplePlanCache() = default;
detail::SamplePlanCache::~SamplePlanCache() = default;

Status detail::measure_with_scenes(const MeshView& a, const EmbreeScene& scene_a_ref,
                                   const MeshView& b, const EmbreeScene& scene_b_ref,
                                   const MeasureOptions& options, MeasureReport* report,
                                   SamplePlanCache* cache_a) {
  const auto t0 = Clock::now();
  if (!report) return Status::error(StatusCode::kInvalidArgument, "measure: report is null");
  *report = MeasureReport{};
  if (!(options.samples_per_face > 0.0) || !std::isfinite(options.samples_per_face))
    return Status::error(StatusCode::kInvalidArgument, "measure: samples per face must be > 0");
  if (options.vertex_stride == 0)
    return Status::error(StatusCode::kInvalidArgument, "measure: vertex stride must be >= 1");
  const EmbreeScene* scene_a = &scene_a_ref;
  const EmbreeScene* scene_b = &scene_b_ref;
  report->skipped_triangles_a = scene_a->skipped_triangles();
  report->skipped_triangles_b = scene_b->skipped_triangles();
  if (scene_a->scene_triangles() == 0)
    return Status::error(StatusCode::kInvalidArgument, "A: mesh has no triangles with area");
  if (scene_b->scene_triangles() == 0)
    return Status::error(StatusCode::kInvalidArgument, "B: mesh has no triangles with area");

  const auto t1 = Clock::now();
  const double n_real =
      options.samples_per_face * double(std::max(a.triangle_count, b.triangle_count));
  if (n_real > double(kMaxSamples))
    return Status::error(StatusCode::kInvalidArgument,
                         "measure: " + std::to_string(uint64_t(n_real)) +
                             " samples per direction is more than the limit of " +
                             std::to_string(kMaxSamples) + "; lower --samples");
  const uint64_t n = std::max<uint64_t>(1, uint64_t(std::llround(n_real)));

  SamplePlan plan_b, own_plan_a;
  SamplePlan* plan_a_ptr = &own_plan_a;
  if (cache_a) {
    auto& d = cache_a->data;
    if (!d || d->positions != a.positions || d->indices != a.indices ||
        d->vertex_count != a.vertex_count || d->triangle_count != a.triangle_count || d->n != n ||
        d->stride != options.vertex_stride) {
      d = std::make_unique<SamplePlanCache::Data>();
      if (Status s = plan_samples(a, n, options.vertex_stride, &d->plan); !s.ok()) {
        d.reset();
        return Status::error(s.code, "A: " + s.message);
      }
      d->positions = a.positions;
      d->indices = a.indices;
      d->vertex_count = a.vertex_count;
      d->triangle_count = a.triangle_count;
      d->n = n;
      d->stride = options.vertex_stride;
    }
    plan_a_ptr = &d->plan;
  } else if (Status s = plan_samples(a, n, options.vertex_stride, &own_plan_a); !s.ok()) {
    return Status::error(s.code, "A: " + s.message);
  }
  const SamplePlan& plan_a = *plan_a_ptr;
  if (Status s = plan_samples(b, n, options.vertex_stride, &plan_b); !s.ok())
    return Status::error(s.code, "B: " + s.message);

  // Face distances of both directions in one array, so the pooled
  // percentiles need no copy.
  const uint64_t fa = plan_a.face_samples(), fb = plan_b.face_samples();
  std::vector<float> face_dist(fa + fb);
  std::vector<Direction> dirs(2);
  dirs[0] =
      Direction{&plan_a, scene_b, 0, std::vector<float>(plan_a.vertices.size()), face_dist.data()};
  dirs[1] = Direction{&plan_b, scene_a, 1, std::vector<float>(plan_b.vertices.size()),
                      face_dist.data() + fa};

  std::vector<Task> tasks;
  for (int d = 0; d < 2; ++d) {
    const SamplePlan& p = *dirs[size_t(d)].plan;
    for (size_t i = 0; i < p.vertices.size(); i += kVertexChunk)
      tasks.push_back({d, 0, i, std::min(p.vertices.size(), i + kVertexChunk)});
    for (uint64_t i = 0; i < p.edge_samples(); i += kSampleChunk)
      tasks.push_back({d, 1, i, std::min(p.edge_samples(), i + kSampleChunk)});
    for (uint64_t i = 0; i < p.face_samples(); i += kSampleChunk)
      tasks.push_back({d, 2, i, std::min(p.face_samples(), i + kSampleChunk)});
  }
  std::vector<Partial> partial(tasks.size());
  parallel_for(options.threads, tasks.size(),
               [&](size_t i, unsigned) { run_task(tasks[i], options.seed, dirs, &partial[i]); });

  // Reduce in task order: the same sums on any thread count.
  DistanceStats* stats[2] = {&report->a_to_b, &report->b_to_a};
  double sum[2] = {0, 0}, sum2[2] = {0, 0};
  for (size_t i = 0; i < tasks.size(); ++i) {
    const int d = tasks[i].direction;
    stats[d]->max = std::max(stats[d]->max, partial[i].max);
    sum[d] += partial[i].sum;
    sum2[d] += partial[i].sum2;
  }
  for (int d = 0; d < 2; ++d) {
    const SamplePlan& p = *dirs[size_t(d)].plan;
    DistanceStats& s = *stats[d];
    s.vertex_samples = p.vertices.size();
    s.edge_samples = p.edge_samples();
    s.face_samples = p.face_samples();
    if (s.face_samples) {
      s.mean = sum[d] / double(s.face_samples);
      s.rms = std::sqrt(sum2[d] / double(s.face_samples));
    }
  }
  DistanceStats& c = report->combined;
  c.vertex_samples = report->a_to_b.vertex_samples + report->b_to_a.vertex_samples;
  c.edge_samples = report->a_to_b.edge_samples + report->b_to_a.edge_samples;
  c.face_samples = fa + fb;
  c.max = std::max(report->a_to_b.max, report->b_to_a.max);
  if (c.face_samples) {
    c.mean = (sum[0] + sum[1]) / double(c.face_samples);
    c.rms = std::sqrt((sum2[0] + sum2[1]) / double(c.face_samples));
  }
  if (options.element_distances) {  // before the percentiles reorder face_dist
    for (int d = 0; d < 2; ++d) {
      const SamplePlan& p = *dirs[size_t(d)].plan;
      const float* dist = dirs[size_t(d)].face_dist;
      ElementDistances& e = report->elements[d];
      e.vertex.assign(p.mesh.vertex_count, std::numeric_limits<float>::quiet_NaN());
      for (size_t i = 0; i < p.vertices.size(); ++i)
        e.vertex[p.vertices[i]] = dirs[size_t(d)].vertex_dist[i];
      e.face_max.assign(p.mesh.triangle_count, 0.0f);
      e.face_sum.assign(p.mesh.triangle_count, 0.0f);
      for (size_t f = 0; f < p.mesh.triangle_count; ++f)
        for (uint64_t i = p.face_offset[f]; i < p.face_offset[f + 1]; ++i) {
          e.face_max[f] = std::max(e.face_max[f], dist[i]);
          e.face_sum[f] += dist[i];
        }
    }
  }
  percentiles(face_dist.data(), face_dist.data() + fa, &report->a_to_b);
  percentiles(face_dist.data() + fa, face_dist.data() + fa + fb, &report->b_to_a);
  percentiles(face_dist.data(), face_dist.data() + fa + fb, &c);

  if (options.vertex_distances) {
    report->a_vertex_distance.assign(a.vertex_count, std::numeric_limits<float>::quiet_NaN());
    for (size_t i = 0; i < plan_a.vertices.size(); ++i)
      report->a_vertex_distance[plan_a.vertices[i]] = dirs[0].vertex_dist[i];
  }
  bounding_diagonal(a, &report->diagonal);
  report->query_seconds = since(t1);
  report->seconds = since(t0);
  return Status::success();
}

}  // namespace qc

// The out-of-core driver: the in-core driver (simplify_prepared, with its
// grid search and stage order) fed by a TriangleStream, one pass at a time.
//
//   open (header, vertices) -> pass 1: bounds, total weight, referenced
//   vertices, index check, the search's sample [, vertex weights]
//   -> bin_vertices -> pass 2: accumulate_quadrics + remap_filter_triangles
//   per chunk -> solve_representatives -> dedupe_compact -> output
//
// A target count adds one pass per grid the search evaluates (usually one);
// --grid runs exactly the two passes.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <functional>
#include <mutex>
#include <string>
#include <system_error>
#include <thread>

#include "backends/registry.h"
#include "core/grid.h"
#include "core/out_of_memory.h"
#include "core/parallel.h"
#include "pipeline/attributes.h"
#include "pipeline/clusterer.h"
#include "pipeline/grid_search.h"
#include "simplify/simplify.h"
#include "stream/triangle_stream.h"

namespace qc {
namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

std::string human_bytes(double b) {
  char buf[32];
  if (b >= 1e9)
    std::snprintf(buf, sizeof buf, "%.2f GB", b / 1e9);
  else if (b >= 1e6)
    std::snprintf(buf, sizeof buf, "%.1f MB", b / 1e6);
  else
    std::snprintf(buf, sizeof buf, "%.0f kB", b / 1e3);
  return buf;
}

std::string human_count(double n) {
  char buf[32];
  if (n >= 1e6)
    std::snprintf(buf, sizeof buf, "%.1fM", n / 1e6);
  else if (n >= 1e3)
    std::snprintf(buf, sizeof buf, "%.1fk", n / 1e3);
  else
    std::snprintf(buf, sizeof buf, "%.0f", n);
  return buf;
}

// One line on stderr, redrawn at most 5 times a second: the pass, bytes and
// triangles done, the rate, the time left in this pass.
class Progress {
 public:
  explicit Progress(bool on) : on_(on) {}
  ~Progress() { done(); }
  void start(std::string label) {
    label_ = std::move(label);
    t0_ = Clock::now();
    last_ = t0_ - std::chrono::seconds(1);
  }
  void update(const stream::StreamPosition& p) {
    if (!on_) return;
    const auto now = Clock::now();
    if (now - last_ < std::chrono::milliseconds(200)) return;
    last_ = now;
    const double t = std::chrono::duration<double>(now - t0_).count();
    double frac = -1;
    if (p.bytes_total > 0)
      frac = double(p.bytes) / double(p.bytes_total);
    else if (p.triangles_total > 0)
      frac = double(p.triangles) / double(p.triangles_total);
    char bar[24];
    const int fill = frac >= 0 ? int(std::clamp(frac, 0.0, 1.0) * 20) : 0;
    for (int i = 0; i < 20; ++i) bar[i] = i < fill ? '#' : (frac >= 0 ? '.' : '?');
    bar[20] = 0;
    std::string line = "\r" + label_ + " [" + bar + "] ";
    line += human_bytes(double(p.bytes));
    if (p.bytes_total > 0) line += " / " + human_bytes(double(p.bytes_total));
    line += ", " + human_count(double(p.triangles));
    if (p.triangles_total > 0) line += " / " + human_count(double(p.triangles_total));
    line += " triangles";
    if (t > 0) line += ", " + human_count(double(p.triangles) / t) + " tri/s";
    if (frac > 0.01 && t > 0) {
      char buf[32];
      std::snprintf(buf, sizeof buf, ", %.0f s left", t * (1.0 - frac) / frac);
      line += buf;
    }
    line += "\033[K";
    std::fputs(line.c_str(), stderr);
    shown_ = true;
  }
  void done() {
    if (on_ && shown_) std::fputs("\r\033[K", stderr);
    shown_ = false;
  }

 private:
  bool on_;
  bool shown_ = false;
  std::string label_;
  Clock::time_point t0_, last_;
};

// The chunk buffers, kept from pass to pass: a fresh 12 MB buffer grown in
// steps is ~6,000 page faults, per buffer and pass, in the reader thread.
// Three go round, so consecutive chunks never share a pointer (backends that
// keep a device copy of the mesh know it by its pointers).
struct ChunkBuffers {
  static constexpr size_t kSlots = 3;
  std::vector<uint32_t> indices[kSlots];
  // Room for a whole chunk up front (no regrowth), where the chunk's size is
  // known to be needed: capped by the triangles the header announces.
  void reserve(size_t chunk, uint64_t known_triangles) {
    const size_t n =
        3 * size_t(known_triangles > 0 ? std::min<uint64_t>(chunk, known_triangles) : 0);
    for (std::vector<uint32_t>& v : indices) v.reserve(n);
  }
};

// One pass over the stream: the reader (parsing, the index checks) runs
// one chunk ahead in a second thread while this one consumes, so reading
// and the stages overlap on two cores. Chunks arrive in order, whatever the
// timing: the results are those of a plain loop.
class PassRunner {
 public:
  using Consume = std::function<Status(const std::vector<uint32_t>& chunk)>;

  PassRunner(stream::TriangleStream& in, size_t chunk, ChunkBuffers& buffers, Progress& progress)
      : in_(in), chunk_(chunk), progress_(progress) {
    for (size_t k = 0; k < kSlots; ++k) slots_[k].indices = &buffers.indices[k];
  }

  Status run(const Consume& consume) {
    if (Status s = in_.rewind(); !s.ok()) return s;
    for (Slot& slot : slots_) slot.full = false;
    stop_ = false;
    std::thread reader;
    try {
      reader = std::thread([this] { read_all(); });
    } catch (const std::system_error&) {
      return out_of_memory_status("starting the reader thread");
    }
    Status status;
    for (size_t k = 0;; k = (k + 1) % kSlots) {
      Slot& slot = slots_[k];
      {
        std::unique_lock<std::mutex> lock(mutex_);
        cv_.wait(lock, [&] { return slot.full; });
      }
      if (!slot.status.ok()) {
        status = slot.status;
        break;
      }
      if (slot.indices->empty()) break;  // the end
      peak_bytes_ = std::max<uint64_t>(peak_bytes_, slot.indices->capacity() * sizeof(uint32_t));
      const auto t0 = Clock::now();
      // Caught here, so the reader is always stopped and joined.
      status = guard_out_of_memory([&] { return consume(*slot.indices); });
      consume_seconds_ += seconds_since(t0);
      progress_.update(slot.position);
      {
        std::lock_guard<std::mutex> lock(mutex_);
        slot.full = false;
      }
      cv_.notify_all();
      if (!status.ok()) break;
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    cv_.notify_all();
    reader.join();
    progress_.done();
    return status;
  }
  uint64_t peak_bytes() const { return peak_bytes_; }
  double consume_seconds() const { return consume_seconds_; }

 private:
  static constexpr size_t kSlots = ChunkBuffers::kSlots;
  struct Slot {
    std::vector<uint32_t>* indices = nullptr;
    stream::StreamPosition position;
    Status status;
    bool full = false;
  };

  void read_all() {
    for (size_t k = 0;; k = (k + 1) % kSlots) {
      Slot& slot = slots_[k];
      {
        std::unique_lock<std::mutex> lock(mutex_);
        cv_.wait(lock, [&] { return !slot.full || stop_; });
        if (stop_) return;
      }
      slot.status = guard_out_of_memory([&] {
        StageLabel stage("reading triangles");
        return in_.next_chunk(chunk_, slot.indices);
      });
      slot.position = in_.position();
      const bool last = !slot.status.ok() || slot.indices->empty();
      {
        std::lock_guard<std::mutex> lock(mutex_);
        slot.full = true;
      }
      cv_.notify_all();
      if (last) return;
    }
  }

  stream::TriangleStream& in_;
  size_t chunk_;
  Progress& progress_;
  Slot slots_[kSlots];
  std::mutex mutex_;
  std::condition_variable cv_;
  bool stop_ = false;
  uint64_t peak_bytes_ = 0;
  double consume_seconds_ = 0;
};

// The clusterer's triangles: each for_each is one pass over the stream.
class StreamChunks final : public TriangleChunks {
 public:
  StreamChunks(stream::TriangleStream& s, const MeshView& mesh, size_t chunk, ChunkBuffers& buffers,
               Progress& progress)
      : stream_(s), mesh_(mesh), chunk_(chunk), buffers_(buffers), progress_(progress) {}

  Status for_each(const Visit& visit) override {
    const auto t0 = Clock::now();
    ++passes_;
    progress_.start("pass " + std::to_string(passes_ + 1));
    PassRunner pass(stream_, chunk_, buffers_, progress_);
    size_t done = 0;
    Status s = pass.run([&](const std::vector<uint32_t>& chunk) {
      const size_t n = chunk.size() / 3;
      MeshView view = mesh_;
      view.indices = chunk.data();
      view.triangle_count = n;
      done += n;
      return visit(view, 0, n);
    });
    if (!s.ok()) return s;
    peak_bytes_ = std::max(peak_bytes_, pass.peak_bytes());
    if (done != mesh_.triangle_count)
      return Status::error(StatusCode::kIoError,
                           "the input changed while it was read (a pass gave " +
                               std::to_string(done) + " triangles, the first " +
                               std::to_string(mesh_.triangle_count) + ")");
    // What the stages did not use of this pass: reading, waiting for it.
    read_seconds_ += seconds_since(t0) - pass.consume_seconds();
    return Status::success();
  }
  const MeshView* sample(size_t stride) override {
    return stride == sample_stride_ && stride > 0 ? &sample_view_ : nullptr;
  }

  void set_sample(size_t stride, const std::vector<uint32_t>& indices) {
    sample_stride_ = stride;
    sample_view_ = mesh_;
    sample_view_.indices = indices.data();
    sample_view_.triangle_count = indices.size() / 3;
  }
  uint32_t passes() const { return passes_; }
  uint64_t peak_bytes() const { return peak_bytes_; }
  double read_seconds() const { return read_seconds_; }

 private:
  stream::TriangleStream& stream_;
  MeshView mesh_;
  size_t chunk_;
  ChunkBuffers& buffers_;
  Progress& progress_;
  uint32_t passes_ = 0;
  uint64_t peak_bytes_ = 0;
  double read_seconds_ = 0;
  size_t sample_stride_ = 0;
  MeshView sample_view_;
};

}  // namespace

bool can_stream(const std::string& path) { return stream::can_stream(path); }

namespace {

Status run_simplify_stream(const std::string& path, const SimplifyOptions& options,
                           const StreamOptions& so, Mesh* output, SimplifyStats* stats_out) {
  const auto t_start = Clock::now();
  if (Status s = check_options(options); !s.ok()) return s;
  if (so.chunk_triangles == 0)
    return Status::error(StatusCode::kInvalidArgument, "chunk size must be at least 1 triangle");
  if (so.have_bounds)
    for (int a = 0; a < 3; ++a)
      if (!(so.bounds_min[a] <= so.bounds_max[a]) || !std::isfinite(so.bounds_min[a]) ||
          !std::isfinite(so.bounds_max[a]))
        return Status::error(StatusCode::kInvalidArgument,
                             "bounds must be finite with min <= max on every axis");
  *output = Mesh{};
  SimplifyStats stats;
  stats.backend = backend_name(options.backend);
  Status status;
  std::unique_ptr<ComputeBackend> backend = make_backend(options, &status);
  if (!backend) return status;
  // Chunks the backend can take in one call (its largest buffer), with room
  // for quads: a chunk may go past its size to keep a polygon's fan whole.
  size_t chunk_triangles = so.chunk_triangles;
  if (const uint64_t per_call = backend->max_triangles_per_call(); per_call != UINT64_MAX)
    chunk_triangles =
        size_t(std::max<uint64_t>(1, std::min<uint64_t>(chunk_triangles, per_call / 2)));

  std::unique_ptr<stream::TriangleStream> in = stream::make_triangle_stream(path, &status);
  if (!in) return status;
  in->set_threads(resolve_threads(options.threads));
  Progress progress(so.progress);

  // Open: header and vertices (formats parsed whole are parsed here).
  auto t0 = Clock::now();
  StageLabel stage("reading vertices");
  if (Status s = in->open(); !s.ok()) return s;
  if (!options.keep_attributes) in->drop_attributes();
  const size_t nv = in->vertex_count();
  if (nv >= QC_NO_CELL)
    return Status::error(StatusCode::kInvalidArgument, "more than 2^32-1 vertices");
  stats.stage_times.push_back({"read_vertices", seconds_since(t0)});

  const Mesh& attr = in->attributes();
  MeshView input;
  input.positions = in->positions();
  input.vertex_count = nv;
  input.normals = attr.has_normals() ? attr.normals.data() : nullptr;
  input.uvs = attr.has_uvs() ? attr.uvs.data() : nullptr;
  input.colors = attr.has_colors() ? attr.colors.data() : nullptr;
  const bool weights_needed =
      options.keep_attributes && (input.normals || input.uvs || input.colors);

  // Pass 1: what compute_bounds finds, chunk by chunk in triangle order (so
  // the double sums are the in-core ones bit for bit), and the count
  // search's sample (the triangles its in-core run would sample).
  t0 = Clock::now();
  stage.relabel("computing the bounds");
  const uint64_t known = in->triangle_count();
  const bool searching = options.grid == 0 && !options.octree && target_count(options, known) > 0;
  const size_t stride =
      searching && known > 0 ? count_sample_stride(known, target_count(options, known)) : 0;
  std::vector<uint32_t> sample;
  std::vector<double> vertex_weights(weights_needed ? nv : 0, 0.0);
  BoundsPass bp;
  bp.begin(nv, options.threads);
  size_t done = 0;
  progress.start("pass 1");
  ChunkBuffers buffers;
  buffers.reserve(chunk_triangles, known);
  PassRunner pass1(*in, chunk_triangles, buffers, progress);
  if (Status s = pass1.run([&](const std::vector<uint32_t>& chunk) {
        const size_t n = chunk.size() / 3;
        MeshView view = input;
        view.indices = chunk.data();
        view.triangle_count = n;
        if (!bp.add(view, 0, n, done, options.weight)) {
          const size_t t = bp.bounds.bad_triangle;
          const uint32_t* tri = chunk.data() + 3 * (t - done);
          const uint32_t v = tri[0] >= nv ? tri[0] : tri[1] >= nv ? tri[1] : tri[2];
          return Status::error(StatusCode::kInvalidArgument,
                               "triangle " + std::to_string(t) + " references vertex " +
                                   std::to_string(v) + " but the mesh has " + std::to_string(nv) +
                                   " vertices");
        }
        if (weights_needed) add_vertex_weights(view, 0, n, vertex_weights.data());
        if (stride > 0) {
          for (size_t t = (done + stride - 1) / stride * stride; t < done + n; t += stride)
            sample.insert(sample.end(), chunk.begin() + 3 * std::ptrdiff_t(t - done),
                          chunk.begin() + 3 * std::ptrdiff_t(t - done + 1));
        }
        done += n;
        return Status::success();
      });
      !s.ok())
    return s;
  const uint64_t peak_chunk = pass1.peak_bytes();
  stage.relabel("simplifying");
  bp.finish(input.positions);
  MeshBounds& bounds = bp.bounds;
  input.triangle_count = done;
  if (!std::isfinite(bounds.weight_sum_model) || !std::isfinite(bounds.box.diagonal()))
    return Status::error(StatusCode::kInvalidArgument, "mesh is too large to measure in float");
  if (so.have_bounds) {
    for (int a = 0; a < 3; ++a)
      if (bounds.referenced_vertices > 0 &&
          (bounds.box.min[a] < so.bounds_min[a] || bounds.box.max[a] > so.bounds_max[a]))
        return Status::error(StatusCode::kInvalidArgument,
                             "the mesh reaches outside --bounds on axis " +
                                 std::string(1, "xyz"[a]) + " (" +
                                 std::to_string(bounds.box.min[a]) + " .. " +
                                 std::to_string(bounds.box.max[a]) + ")");
    for (int a = 0; a < 3; ++a) {
      bounds.box.min[a] = so.bounds_min[a];
      bounds.box.max[a] = so.bounds_max[a];
    }
  }
  if (Status s = check_extent(bounds.box); !s.ok()) return s;
  stats.input_vertices = nv;
  stats.input_triangles = done;
  for (int a = 0; a < 3; ++a) {
    stats.bbox_min[a] = bounds.box.min[a];
    stats.bbox_max[a] = bounds.box.max[a];
  }
  stats.stage_times.push_back({"bounds", seconds_since(t0)});

  StreamChunks chunks(*in, input, chunk_triangles, buffers, progress);
  // Polygons fan into more triangles than the header's faces: the sample
  // was taken at the wrong stride, so the search starts without it.
  if (stride > 0 && stride == count_sample_stride(done, target_count(options, done)))
    chunks.set_sample(stride, sample);

  if (Status s =
          simplify_prepared(input, options, *backend, bounds, &chunks,
                            weights_needed ? vertex_weights.data() : nullptr, output, &stats);
      !s.ok()) {
    *output = Mesh{};
    return s;
  }
  stats.stage_times.push_back({"read_faces", chunks.read_seconds()});
  stats.stream.input_passes = 1 + chunks.passes();
  stats.stream.input_file_reads = in->input_reads();
  stats.stream.peak_chunk_bytes = std::max(peak_chunk, chunks.peak_bytes());
  stats.stream.staged_vertex_bytes =
      in->staged_bytes() + vertex_weights.capacity() * sizeof(double);
  stats.stream.input_mode = in->description();
  stats.total_seconds = seconds_since(t_start);
  if (stats_out) *stats_out = stats;
  return Status::success();
}

}  // namespace

// No exception leaves it, and a failure leaves no partial output.
Status simplify_stream(const std::string& path, const SimplifyOptions& options,
                       const StreamOptions& so, Mesh* output, SimplifyStats* stats_out) {
  if (!output) return Status::error(StatusCode::kInvalidArgument, "no output mesh given");
  Status s = guard_out_of_memory(
      [&] { return run_simplify_stream(path, options, so, output, stats_out); });
  if (!s.ok()) *output = Mesh{};
  return s;
}

}  // namespace qc

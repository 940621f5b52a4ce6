// The OpenCL backend: each stage of pipeline/backend.h as the kernels of the
// file named after it in kernels/, run by the stage class of the same name
// (host/backends/opencl/stages.h, one .cpp per stage). Results equal the CPU
// reference (host/cpu) by construction; see each kernel file's header for
// how. This file composes the stages into a backend, keeps idle backends
// between simplify() calls, lends them out (with PoCL's basic device beside
// its pthread device for small dedupes), and answers the device queries.
//
// Buffers: the mesh's positions and indices are wrapped once per simplify()
// (host/backends/opencl/mesh_buffers.h); per-cell and scratch buffers grow and are
// reused across the grid search's runs and, through the idle backends,
// across simplify() calls.
#include "opencl/opencl_backend.h"

#include <algorithm>
#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <memory>
#include <mutex>

#include "backends/forwarding_backend.h"
#include "backends/idle_pool.h"
#include "backends/registry.h"
#include "opencl/cl_runtime.h"
#include "opencl/device_queue.h"
#include "opencl/mesh_buffers.h"
#include "opencl/stages.h"

// The layout shared with the kernels (host/core/layout.h): sizes and offsets
// the OpenCL C side assumes.
static_assert(sizeof(QcCellQuadric) == 8 * QC_QUADRIC_TERMS, "QcCellQuadric: 11 longs");
static_assert(offsetof(QcCellQuadric, q) == 0);
static_assert(sizeof(QcCellSums) == 32, "QcCellSums: 4 longs");
static_assert(offsetof(QcCellSums, sum) == 0 && offsetof(QcCellSums, count) == 24);
static_assert(sizeof(QcGridParams) == 48, "QcGridParams is passed by value to kernels");
static_assert(offsetof(QcGridParams, origin) == 0);
static_assert(offsetof(QcGridParams, scale) == 12);
static_assert(offsetof(QcGridParams, resolution) == 16);
static_assert(offsetof(QcGridParams, dims) == 20);
static_assert(offsetof(QcGridParams, quadric_factor) == 32);
static_assert(offsetof(QcGridParams, position_factor) == 36);
static_assert(offsetof(QcGridParams, weight_mode) == 40);
static_assert(sizeof(qc_i64) == 8 && sizeof(qc_u64) == 8 && sizeof(qc_u32) == 4);

namespace qc {
namespace ocl {
namespace {

// The most scratch memory an idle backend keeps for the next simplify()
// call; above it (a 10M-triangle run's tables) touching fresh memory again
// costs less than holding it.
constexpr uint64_t kIdleKeepBytes = uint64_t(256) << 20;

uint64_t max_alloc_for(const Runtime* rt, const BackendConfig& cfg) {
  const uint64_t device = rt->device().max_alloc;
  return cfg.max_alloc ? std::min<uint64_t>(cfg.max_alloc, device) : device;
}

// The five stages on one device queue.
class Backend final : public OpenClBackend {
 public:
  // dedupe_only: only dedupe_compact's kernels are made (the small-work
  // backend beside a pthread device's; see Lease).
  Backend(Runtime* rt, const BackendConfig& cfg, bool dedupe_only = false)
      : rt_(rt),
        cfg_(cfg),
        dedupe_only_(dedupe_only),
        q_(rt, rt->device().max_alloc),
        mesh_(&q_, max_alloc_for(rt, cfg)),
        bin_(&q_, &mesh_),
        remap_(&q_, &mesh_),
        accumulate_(&q_, &mesh_, &cfg_, remap_.survivors()),
        solve_(&q_, &mesh_, &bin_, &accumulate_),
        dedupe_(&q_, &cfg_) {}

  // The stages' kernels, in kernel-file order.
  Status init() {
    std::lock_guard<std::mutex> lock(rt_->mutex());
    if (!dedupe_only_) {
      if (Status s = bin_.init(); !s.ok()) return s;
      if (Status s = accumulate_.init(); !s.ok()) return s;
      if (Status s = solve_.init(); !s.ok()) return s;
      if (Status s = remap_.init(); !s.ok()) return s;
    }
    return dedupe_.init();
  }

  const char* name() const override { return "opencl"; }
  const Runtime* runtime() const { return rt_; }
  const BackendConfig& config() const { return cfg_; }
  bool dedupe_only() const { return dedupe_only_; }
  std::string small_work_device() const override { return ""; }
  uint64_t small_work_calls() const override { return 0; }

  // Between loans (see IdleBackends): forget everything that names the
  // caller's memory (the mesh, the referenced bits, the vertex cells'
  // table), which the caller may free or reuse at the same address; keep
  // the scratch buffers unless they hold more than kIdleKeepBytes.
  void end_lease() {
    clFinish(rt_->queue());
    mesh_.end_lease();
    bin_.end_lease();
    accumulate_.end_lease();
    q_.end_lease();
    const uint64_t held = mesh_.held_bytes() + bin_.held_bytes() + accumulate_.held_bytes() +
                          solve_.held_bytes() + remap_.held_bytes() + dedupe_.held_bytes();
    if (held > kIdleKeepBytes) {
      mesh_.release();
      bin_.release();
      accumulate_.release();
      solve_.release();
      remap_.release();
      dedupe_.release();
    }
  }
  std::string device_name() const override { return rt_->device().name; }
  Accumulation last_accumulation() const override { return accumulate_.last_accumulation(); }
  std::vector<std::pair<std::string, double>> kernel_seconds() const override {
    return {q_.kernel_seconds().begin(), q_.kernel_seconds().end()};
  }
  void reset_profile() override { q_.reset_profile(); }

  Status bin_vertices(const MeshView& mesh, const uint64_t* referenced, const GridSpec& grid,
                      CellTable* cells) override {
    return bin_.run(mesh, referenced, grid, cells);
  }
  // One accumulation: the table goes up once, every chunk adds to it on the
  // device (filtering in the same kernel where the open tables allow:
  // AccumulateQuadricsStage::filters_in_open_tables), and the sums come back
  // once.
  Status accumulate_quadrics(TriangleChunks& triangles, const GridSpec& grid, CellTable* cells,
                             uint64_t* zero_area, TriangleCells* survivors) override {
    if (Status s = accumulate_.begin(*cells); !s.ok()) return s;
    if (Status s = triangles.for_each([&](const MeshView& mesh, size_t first, size_t count) {
          if (!survivors) return accumulate_.add(mesh, first, count, grid, cells, nullptr);
          if (count > 0 && cells->cell_count() > 0 && accumulate_.filters_in_open_tables())
            return accumulate_.add(mesh, first, count, grid, cells, survivors);
          if (Status st = accumulate_.add(mesh, first, count, grid, cells, nullptr); !st.ok())
            return st;
          return remap_.run(mesh, first, count, *cells, survivors);
        });
        !s.ok())
      return s;
    return accumulate_.end(cells, zero_area);
  }
  bool accumulates_while_filtering() const override {
    return accumulate_.accumulates_while_filtering();
  }
  Status solve_representatives(const MeshView& mesh, const GridSpec& grid, Representative mode,
                               CellTable* cells) override {
    return solve_.run(mesh, grid, mode, cells);
  }
  Status remap_filter_triangles(TriangleChunks& triangles, const CellTable& cells,
                                TriangleCells* out) override {
    return triangles.for_each([&](const MeshView& mesh, size_t first, size_t count) {
      return remap_.run(mesh, first, count, cells, out);
    });
  }
  Status dedupe_compact(const TriangleCells& triangles, size_t cell_count, bool drop_opposite,
                        CompactMesh* out) override {
    return dedupe_.run(triangles, cell_count, drop_opposite, out);
  }
  void cells_changed(const CellTable& cells) override { mesh_.cells_changed(cells); }

 private:
  Runtime* rt_;
  BackendConfig cfg_;
  bool dedupe_only_ = false;
  DeviceQueue q_;
  MeshBuffers mesh_;
  BinVerticesStage bin_;
  RemapFilterTrianglesStage remap_;  // before accumulate_, which gathers with its survivors
  AccumulateQuadricsStage accumulate_;
  SolveRepresentativesStage solve_;
  DedupeCompactStage dedupe_;
};

// Backends kept between simplify() calls: every call makes a backend, and a
// fresh one allocates its scratch buffers again, which on CPU devices are
// first touched by the kernels: slow on a VM (docs/design.md#idle-backends).
// One idle backend per (runtime, configuration) is kept; concurrent callers beyond it
// get fresh ones. Never destroyed, like the runtimes (releasing cl objects
// from static destructors races the ICD loader's teardown at exit).
class IdleBackends {
 public:
  static IdleBackends& get() {
    static IdleBackends* pool = new IdleBackends;
    return *pool;
  }
  std::unique_ptr<Backend> take(const Runtime* rt, const BackendConfig& cfg, bool dedupe_only) {
    return pool_.take([&](const Backend& b) { return same(b, rt, cfg, dedupe_only); });
  }
  void give_back(std::unique_ptr<Backend> b) {
    b->end_lease();
    const Runtime* rt = b->runtime();
    const BackendConfig cfg = b->config();
    const bool dedupe_only = b->dedupe_only();
    pool_.give_back(std::move(b), [&](const Backend& o) { return same(o, rt, cfg, dedupe_only); });
  }

 private:
  static bool same(const Backend& b, const Runtime* rt, const BackendConfig& c, bool dedupe_only) {
    const BackendConfig& a = b.config();
    return b.runtime() == rt && b.dedupe_only() == dedupe_only && a.max_alloc == c.max_alloc &&
           a.accumulation == c.accumulation && a.dedupe == c.dedupe;
  }
  IdlePool<Backend> pool_;
};

// Below this many triangles a dedupe runs on the small-work device, where a
// small dedupe costs less than pthread's hand-off alone. The threshold stays
// on the safe side of the crossover, which lies between 10k and 100k
// triangles for the three-command form and above 100k for dedupe_one
// (docs/design.md#dedupe).
constexpr size_t kSmallDedupe = 32768;

// What create_backend hands out: a backend on loan, given back on
// destruction; beside a PoCL pthread device, a dedupe-only backend on PoCL's
// basic device for small dedupes. pthread hands every command to its worker
// threads and the host waits to be woken, a round trip as long as the
// reference's whole dedupe at 1M (BM_opencl_round_trip); basic runs the same
// kernels on the calling thread, at a small fraction of that
// (docs/design.md#dedupe).
class Lease final : public ForwardingBackend<OpenClBackend, Backend> {
 public:
  Lease(std::unique_ptr<Backend> b, std::unique_ptr<Backend> small)
      : ForwardingBackend(std::move(b)), small_(std::move(small)) {}
  ~Lease() override {
    if (ended_by_exception()) return;
    IdleBackends::get().give_back(std::move(b_));
    if (small_) IdleBackends::get().give_back(std::move(small_));
  }
  Status dedupe_compact(const TriangleCells& triangles, size_t cell_count, bool drop_opposite,
                        CompactMesh* out) override {
    if (small_ && triangles.cells.size() / 3 < kSmallDedupe) {
      ++small_calls_;
      return small_->dedupe_compact(triangles, cell_count, drop_opposite, out);
    }
    return b_->dedupe_compact(triangles, cell_count, drop_opposite, out);
  }
  std::vector<std::pair<std::string, double>> kernel_seconds() const override {
    if (!small_) return b_->kernel_seconds();
    std::map<std::string, double> seconds;
    for (const auto& [stage, t] : b_->kernel_seconds()) seconds[stage] += t;
    for (const auto& [stage, t] : small_->kernel_seconds()) seconds[stage] += t;
    return {seconds.begin(), seconds.end()};
  }
  void reset_profile() override {
    b_->reset_profile();
    if (small_) small_->reset_profile();
  }
  std::string small_work_device() const override { return small_ ? small_->device_name() : ""; }
  uint64_t small_work_calls() const override { return small_calls_; }
  std::string device_name() const override { return b_->device_name(); }
  Accumulation last_accumulation() const override { return b_->last_accumulation(); }

 private:
  std::unique_ptr<Backend> small_;  // null unless beside a PoCL pthread device with basic present
  uint64_t small_calls_ = 0;
};

uint64_t env_u64(const char* name) {
  const char* v = std::getenv(name);
  if (!v || !*v) return 0;
  char* end = nullptr;
  double x = std::strtod(v, &end);
  if (end && (*end == 'k' || *end == 'K')) x *= 1024;
  if (end && (*end == 'm' || *end == 'M')) x *= 1024 * 1024;
  if (end && (*end == 'g' || *end == 'G')) x *= 1024.0 * 1024 * 1024;
  return x > 0 ? uint64_t(x) : 0;
}

std::unique_ptr<Backend> leased_backend(Runtime* rt, const BackendConfig& cfg, bool dedupe_only,
                                        Status* status) {
  std::unique_ptr<Backend> b = IdleBackends::get().take(rt, cfg, dedupe_only);
  if (b) return b;
  b = std::make_unique<Backend>(rt, cfg, dedupe_only);
  *status = b->init();
  if (!status->ok()) return nullptr;
  return b;
}

// The runtime of PoCL's basic device on the platform of `main` when `main` is
// PoCL's pthread device, else null; looked up once per main runtime.
Runtime* basic_runtime_beside(const Runtime& main) {
  static std::mutex mutex;
  static std::map<const Runtime*, Runtime*>* found = new std::map<const Runtime*, Runtime*>;
  std::lock_guard<std::mutex> lock(mutex);
  if (auto it = found->find(&main); it != found->end()) return it->second;
  Runtime* basic = nullptr;
  const DeviceInfo& d = main.device();
  std::vector<DeviceInfo> devices;
  if (d.name.rfind("pthread", 0) == 0 &&
      d.platform_name.find("Portable Computing Language") != std::string::npos &&
      list_devices(&devices).ok())
    for (const DeviceInfo& o : devices)
      if (o.platform == d.platform && o.name.rfind("basic", 0) == 0 && unusable_reason(o).empty()) {
        if (!Runtime::shared(std::to_string(o.index), &basic).ok()) basic = nullptr;
        break;
      }
  (*found)[&main] = basic;
  return basic;
}

}  // namespace

std::unique_ptr<OpenClBackend> create_backend(const BackendConfig& config, Status* status) {
  BackendConfig cfg = config;
  if (!cfg.max_alloc) cfg.max_alloc = env_u64("QUADCELL_CL_MAX_ALLOC");
  if (cfg.accumulation == Accumulation::kAuto) {
    if (const char* a = std::getenv("QUADCELL_CL_ACCUMULATE")) {
      if (std::string(a) == "atomic") cfg.accumulation = Accumulation::kAtomic;
      if (std::string(a) == "private") cfg.accumulation = Accumulation::kPrivate;
    }
  }
  if (cfg.dedupe == DedupeInsert::kAuto) {
    if (const char* a = std::getenv("QUADCELL_CL_DEDUPE")) {
      if (std::string(a) == "atomic") cfg.dedupe = DedupeInsert::kAtomic;
      if (std::string(a) == "owned") cfg.dedupe = DedupeInsert::kOwned;
    }
  }
  Runtime* rt = nullptr;
  *status = Runtime::shared(cfg.device, &rt);
  if (!status->ok()) return nullptr;
  std::unique_ptr<Backend> b = leased_backend(rt, cfg, /*dedupe_only=*/false, status);
  if (!b) return nullptr;
  // The small-work backend is an optimisation: without it (no basic device,
  // or it fails to start), every dedupe runs on the main device.
  std::unique_ptr<Backend> small;
  if (Runtime* basic = basic_runtime_beside(*rt)) {
    Status ignored;
    small = leased_backend(basic, cfg, /*dedupe_only=*/true, &ignored);
  }
  return std::make_unique<Lease>(std::move(b), std::move(small));
}

void request_pocl_basic_device() {
  if (!std::getenv("POCL_DEVICES")) ::setenv("POCL_DEVICES", "pthread basic", 0);
}

Status startup_report(const std::string& device, StartupReport* out) {
  Runtime* rt = nullptr;
  if (Status s = Runtime::shared(device, &rt); !s.ok()) return s;
  *out = StartupReport{};
  double builds = 0;
  for (const auto& [name, t] : rt->build_timings()) {
    out->builds.emplace_back(name, t.seconds);
    out->cached.push_back(t.from_cache);
    builds += t.seconds;
  }
  out->context_seconds = rt->setup_seconds() - builds;
  return Status::success();
}

Status build_kernel_source(const std::string& device, const std::string& file_name,
                           const std::string& source) {
  Runtime* rt = nullptr;
  if (Status s = Runtime::shared(device, &rt); !s.ok()) return s;
  std::lock_guard<std::mutex> lock(rt->mutex());
  Program p;
  return rt->build(file_name, source, &p);
}

Status describe_devices(std::string* text) {
  std::vector<DeviceInfo> devices;
  if (Status s = list_devices(&devices); !s.ok()) return s;
  std::string out;
  std::string platform;
  char buf[512];
  for (const DeviceInfo& d : devices) {
    if (d.platform_name != platform) {
      platform = d.platform_name;
      out += "platform: " + d.platform_name + " (" + d.platform_version + ")\n";
    }
    const std::string why = unusable_reason(d);
    std::snprintf(
        buf, sizeof buf,
        "  device %d: %s [%s]\n"
        "    vendor %s, %s, driver %s, %s\n"
        "    compute units %u, max work-group %zu, global memory %.1f MiB, max allocation %.1f "
        "MiB, "
        "local memory %.1f KiB\n"
        "    fp64 %s, int64 atomics %s: %s\n",
        d.index, d.name.c_str(), d.type_name().c_str(), d.vendor.c_str(), d.version.c_str(),
        d.driver_version.c_str(), d.c_version.c_str(), d.compute_units, d.max_work_group,
        double(d.global_mem) / 1048576.0, double(d.max_alloc) / 1048576.0,
        double(d.local_mem) / 1024.0, d.has("cl_khr_fp64") ? "yes" : "no",
        d.has("cl_khr_int64_base_atomics") && d.has("cl_khr_int64_extended_atomics") ? "yes" : "no",
        why.empty() ? "usable" : ("unusable (" + why + ")").c_str());
    out += buf;
  }
  *text = out;
  return Status::success();
}

}  // namespace ocl

std::unique_ptr<ComputeBackend> make_opencl_backend(const std::string& device, Status* status) {
  ocl::BackendConfig cfg;
  cfg.device = device;
  return ocl::create_backend(cfg, status);
}

}  // namespace qc

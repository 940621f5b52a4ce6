// The Vulkan backend: the five stages of pipeline/backend.h composed from the
// stage classes (stages.h, one file per stage named after its shader in
// shaders/), on one Device with the buffers they share (device_buffers.h).
// Results equal the CPU reference (host/cpu) by construction; see each
// shader's header for how. Backends are kept idle per device between
// callers (IdleBackends) and handed out on loan (Lease).
#include "vulkan/vulkan_backend.h"

#include <cstdio>
#include <memory>

#include "backends/forwarding_backend.h"
#include "backends/idle_pool.h"
#include "backends/registry.h"
#include "vulkan/device_buffers.h"
#include "vulkan/stages.h"
#include "vulkan/vk_runtime.h"

namespace qc {
namespace vk {
namespace {

// The most buffer memory an idle backend keeps for the next simplify() call
// (10M triangles need ~60 MiB).
constexpr size_t kIdleBytes = size_t(256) << 20;

class Backend final : public VulkanBackend {
 public:
  explicit Backend(std::shared_ptr<Runtime> rt) : dev_(std::move(rt)) {}
  // The stages' buffers; the Device releases the mesh's and its commands.
  ~Backend() override {
    for (Buffer* b : stage_buffers()) dev_.release(b);
  }

  Status init() { return dev_.init(); }
  const Runtime* runtime() const { return dev_.runtime(); }

  // A new caller starts: settings from the environment, a fresh profile.
  void start_lease() { dev_.start_lease(); }

  // The caller is done: forget everything that points into its memory (the
  // imported mesh, which it may free next; whose cells vcell holds), keep
  // the buffers this backend owns for the next caller, unless they are so
  // large that holding them idle costs more than touching them again.
  void end_lease() {
    dev_.forget_mesh();
    shared_.resident.forget();
    accumulate_.end_lease();
    std::vector<Buffer*> owned = stage_buffers();
    for (Buffer* b : dev_.mesh_buffers()) owned.push_back(b);
    size_t bytes = 0;
    for (Buffer* b : owned) bytes += b->bytes;
    if (bytes > kIdleBytes)
      for (Buffer* b : owned) dev_.release(b);
  }

  const char* name() const override { return "vulkan"; }
  std::string device_name() const override { return dev_.info().name; }
  Startup startup() const override {
    const StartupTimes s = dev_.startup();
    return {s.loader, s.instance, s.device, s.pipelines, s.pipeline_cache_loaded};
  }
  std::vector<std::pair<std::string, double>> gpu_seconds() const override {
    return {dev_.gpu_seconds().begin(), dev_.gpu_seconds().end()};
  }
  std::vector<std::pair<std::string, double>> transfer_seconds() const override {
    return {dev_.transfer_seconds().begin(), dev_.transfer_seconds().end()};
  }
  void reset_profile() override { dev_.reset_profile(); }
  // A call's indices and remap's 12 bytes a triangle must fit one allocation.
  uint64_t max_triangles_per_call() const override { return dev_.elements_per_buffer(12); }

  Status bin_vertices(const MeshView& mesh, const uint64_t* referenced, const GridSpec& grid,
                      CellTable* cells) override {
    return bin_.run(mesh, referenced, grid, cells);
  }
  // One accumulation: the table goes up once, every chunk adds to it in
  // the same submission as its filtering where survivors are asked for
  // (stages.h), and the sums come back once.
  Status accumulate_quadrics(TriangleChunks& triangles, const GridSpec& grid, CellTable* cells,
                             uint64_t* zero_area, TriangleCells* survivors) override {
    if (Status s = accumulate_.begin(*cells); !s.ok()) return s;
    if (Status s = triangles.for_each([&](const MeshView& mesh, size_t first, size_t count) {
          if (!survivors) return accumulate_.accumulate(mesh, first, count, grid, cells);
          if (count > 0 && cells->cell_count() > 0)
            return accumulate_.accumulate_and_filter(mesh, first, count, grid, cells, survivors);
          if (Status st = accumulate_.accumulate(mesh, first, count, grid, cells); !st.ok())
            return st;
          return remap_.run(mesh, first, count, *cells, survivors);
        });
        !s.ok())
      return s;
    return accumulate_.end(cells, zero_area);
  }
  bool accumulates_while_filtering() const override { return true; }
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
  void cells_changed(const CellTable& cells) override { shared_.resident.forget(cells); }

 private:
  // Every buffer the backend owns but the mesh's (the Device's).
  std::vector<Buffer*> stage_buffers() {
    std::vector<Buffer*> all = shared_.all();
    for (std::vector<Buffer*> b :
         {bin_.buffers(), solve_.buffers(), remap_.buffers(), dedupe_.buffers()})
      all.insert(all.end(), b.begin(), b.end());
    return all;
  }

  Device dev_;
  SharedBuffers shared_;
  BinVertices bin_{&dev_, &shared_};
  RemapFilterTriangles remap_{&dev_, &shared_};
  AccumulateQuadrics accumulate_{&dev_, &shared_, &remap_};
  SolveRepresentatives solve_{&dev_, &shared_};
  DedupeCompact dedupe_{&dev_, &shared_};
};

// Backends kept between callers. Every simplify() makes a backend, and a
// fresh one allocates its buffers again: on CPU drivers fresh memory is
// first touched by the stages (on a VM that costs more than some stages'
// arithmetic: docs/design.md#idle-backends), on GPUs it is allocations.
// One idle backend per runtime is kept, buffers and all; concurrent callers
// beyond it get fresh ones. Never destroyed (leases may end during static
// destruction, as the benchmarks' cached inputs do); at exit, Drain frees
// the idle backends' buffers while the device, never destroyed (see
// Runtime::get), is still there, and later returns free theirs at once.
class IdleBackends {
 public:
  static IdleBackends& get() {
    static IdleBackends* pool = new IdleBackends;
    static Drain drain{pool};
    return *pool;
  }
  std::unique_ptr<Backend> take(const Runtime* rt) {
    return pool_.take([rt](const Backend& b) { return b.runtime() == rt; });
  }
  void give_back(std::unique_ptr<Backend> b) {
    b->end_lease();
    const Runtime* rt = b->runtime();
    pool_.give_back(std::move(b), [rt](const Backend& o) { return o.runtime() == rt; });
  }

 private:
  struct Drain {
    IdleBackends* pool;
    ~Drain() { pool->pool_.close(); }
  };
  IdlePool<Backend> pool_;
};

// What create_backend hands out: a backend on loan, given back on destruction.
class Lease final : public ForwardingBackend<VulkanBackend, Backend> {
 public:
  explicit Lease(std::unique_ptr<Backend> b) : ForwardingBackend(std::move(b)) {
    b_->start_lease();
  }
  ~Lease() override {
    if (!ended_by_exception()) IdleBackends::get().give_back(std::move(b_));
  }
  std::vector<std::pair<std::string, double>> gpu_seconds() const override {
    return b_->gpu_seconds();
  }
  std::vector<std::pair<std::string, double>> transfer_seconds() const override {
    return b_->transfer_seconds();
  }
  void reset_profile() override { b_->reset_profile(); }
  std::string device_name() const override { return b_->device_name(); }
  Startup startup() const override { return b_->startup(); }
};

}  // namespace

std::unique_ptr<VulkanBackend> create_backend(const std::string& device, Status* status) {
  std::shared_ptr<Runtime> rt = Runtime::get(device, status);
  if (!rt) return nullptr;
  std::unique_ptr<Backend> b = IdleBackends::get().take(rt.get());
  if (!b) {
    b = std::make_unique<Backend>(std::move(rt));
    *status = b->init();
    if (!status->ok()) return nullptr;
  }
  return std::make_unique<Lease>(std::move(b));
}

Status describe_devices(std::string* text) {
  std::vector<DeviceInfo> devices;
  if (Status s = enumerate_devices(&devices); !s.ok()) return s;
  std::string out = "Vulkan devices:\n";
  for (const DeviceInfo& d : devices) {
    char line[512];
    std::snprintf(line, sizeof line,
                  "  [%u] %s (%s, Vulkan %u.%u.%u)%s\n"
                  "      max storage buffer range %llu MiB, largest allocation %llu MiB, %u groups "
                  "per dispatch, "
                  "subgroup %u\n"
                  "      int64 %s, float64 %s, int64 buffer atomics %s, buffer device address %s\n",
                  d.index, d.name.c_str(), d.type.c_str(), VK_API_VERSION_MAJOR(d.api_version),
                  VK_API_VERSION_MINOR(d.api_version), VK_API_VERSION_PATCH(d.api_version),
                  d.usable() ? "" : " [not usable by quadcell]",
                  (unsigned long long)(d.max_storage_buffer_range >> 20),
                  (unsigned long long)(d.max_allocation >> 20), d.max_groups_x, d.subgroup_size,
                  d.int64 ? "yes" : "no", d.float64 ? "yes" : "no", d.int64_atomics ? "yes" : "no",
                  d.device_address ? "yes" : "no");
    out += line;
  }
  *text = out;
  return Status::success();
}

}  // namespace vk

std::unique_ptr<ComputeBackend> make_vulkan_backend(const std::string& device, Status* status) {
  return vk::create_backend(device, status);
}

}  // namespace qc

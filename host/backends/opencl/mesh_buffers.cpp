#include "opencl/mesh_buffers.h"

#include <algorithm>
#include <cstring>

namespace qc::ocl {

Status MeshBuffers::bind(const MeshView& mesh) {
  if (mesh.positions == mesh_pos_ && mesh.vertex_count == mesh_nv_ && mesh.indices == mesh_idx_ &&
      mesh.triangle_count == mesh_nt_)
    return Status::success();
  positions_.reset();
  indices_.reset();
  resident_.forget();
  mesh_pos_ = mesh.positions;
  mesh_nv_ = mesh.vertex_count;
  mesh_idx_ = mesh.indices;
  mesh_nt_ = mesh.triangle_count;
  whole_ = 12 * uint64_t(mesh.vertex_count) <= max_alloc_ &&
           12 * uint64_t(mesh.triangle_count) <= max_alloc_;
  if (!whole_) return Status::success();
  if (mesh.vertex_count)
    if (Status s = q_->host_buffer(mesh.positions, 12 * mesh.vertex_count, &positions_); !s.ok())
      return s;
  if (mesh.triangle_count)
    if (Status s = q_->host_buffer(mesh.indices, 12 * mesh.triangle_count, &indices_); !s.ok())
      return s;
  return Status::success();
}

Status MeshBuffers::vertex_windows(const MeshView& mesh, std::vector<Window>* out) {
  out->clear();
  const size_t nv = mesh.vertex_count;
  if (whole_) {
    out->push_back({0, nv, positions_.get(), nullptr});
    return Status::success();
  }
  const size_t per = std::max<size_t>(64, size_t(max_alloc_ / 12) / 64 * 64);
  window_mems_.clear();
  for (size_t v0 = 0; v0 < nv; v0 += per) {
    const size_t n = std::min(per, nv - v0);
    Mem m;
    if (Status s = q_->host_buffer(mesh.positions + 3 * v0, 12 * n, &m); !s.ok()) return s;
    out->push_back({v0, n, m.get(), nullptr});
    window_mems_.push_back(std::move(m));
  }
  return Status::success();
}

Status MeshBuffers::window_cells(const CellTable& cells, std::vector<Window>* windows,
                                 std::vector<Mem>* keep) {
  if (whole_) {
    if (Status s = resident_cells(cells); !s.ok()) return s;
    (*windows)[0].vertex_cell = vcell_.mem.get();
    return Status::success();
  }
  for (Window& w : *windows) {
    Mem m;
    if (Status s = q_->host_buffer(cells.vertex_cell.data() + w.first, 4 * w.count, &m); !s.ok())
      return s;
    w.vertex_cell = m.get();
    keep->push_back(std::move(m));
  }
  return Status::success();
}

Status MeshBuffers::resident_cells(const CellTable& cells) {
  if (resident_.holds(cells)) return Status::success();
  const size_t n = cells.vertex_cell.size();
  if (Status s = q_->ensure(&vcell_, n * 4); !s.ok()) return s;
  if (Status s = q_->write(vcell_.mem.get(), 0, n * 4, cells.vertex_cell.data()); !s.ok()) return s;
  resident_.mark(cells);
  return Status::success();
}

Status MeshBuffers::triangle_batches(const MeshView& mesh, size_t first, size_t count,
                                     const CellTable& cells, std::vector<TriBatch>* out,
                                     std::vector<Mem>* keep) {
  out->clear();
  if (whole_) {
    if (Status s = resident_cells(cells); !s.ok()) return s;
    TriBatch b;
    b.indices = indices_.get();
    b.tri_begin = first;
    b.count = count;
    b.positions = positions_.get();
    b.vertex_cell = vcell_.mem.get();
    out->push_back(b);
    return Status::success();
  }
  // Chunks small enough that even their gathered corners fit one buffer.
  const size_t per = std::max<size_t>(1, size_t(max_alloc_ / 36));
  for (size_t t0 = first; t0 < first + count; t0 += per) {
    const size_t n = std::min(per, first + count - t0);
    const uint32_t* idx = mesh.indices + 3 * t0;
    uint32_t lo = UINT32_MAX, hi = 0;
    for (size_t i = 0; i < 3 * n; ++i) {
      lo = std::min(lo, idx[i]);
      hi = std::max(hi, idx[i]);
    }
    const uint64_t span = uint64_t(hi) - lo + 1;
    TriBatch b;
    b.count = n;
    Mem mi, mp, mc;
    if (span * 12 <= max_alloc_) {
      // The chunk's vertices fit one window: address them in place.
      if (Status s = q_->host_buffer(idx, 12 * n, &mi); !s.ok()) return s;
      if (Status s = q_->host_buffer(mesh.positions + 3 * size_t(lo), 12 * span, &mp); !s.ok())
        return s;
      if (Status s = q_->host_buffer(cells.vertex_cell.data() + lo, 4 * span, &mc); !s.ok())
        return s;
      b.vbase = lo;
    } else {
      // Scattered corners: gather them per corner.
      std::vector<float> pos(9 * n);
      std::vector<uint32_t> vc(3 * n);
      for (size_t i = 0; i < 3 * n; ++i) {
        std::memcpy(&pos[3 * i], mesh.positions + 3 * size_t(idx[i]), 12);
        vc[i] = cells.vertex_cell[idx[i]];
      }
      if (Status s = q_->copy_buffer(idx, 4, &mi); !s.ok()) return s;
      if (Status s = q_->copy_buffer(pos.data(), 36 * n, &mp); !s.ok()) return s;
      if (Status s = q_->copy_buffer(vc.data(), 12 * n, &mc); !s.ok()) return s;
      b.soup = 1;
    }
    b.indices = mi.get();
    b.positions = mp.get();
    b.vertex_cell = mc.get();
    out->push_back(b);
    keep->push_back(std::move(mi));
    keep->push_back(std::move(mp));
    keep->push_back(std::move(mc));
  }
  return Status::success();
}

void MeshBuffers::end_lease() {
  positions_.reset();
  indices_.reset();
  window_mems_.clear();
  mesh_pos_ = nullptr;
  mesh_idx_ = nullptr;
  mesh_nv_ = mesh_nt_ = 0;
  whole_ = false;
  resident_.forget();
}

}  // namespace qc::ocl

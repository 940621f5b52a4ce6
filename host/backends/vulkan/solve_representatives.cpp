// Stage 3 on Vulkan (shaders/solve_representatives.comp; host/backends/cpu/
// solve_representatives.cpp is the reference): each cell's position sums,
// then its representative and error, solved from its quadric (quadric and
// mean modes) or chosen among its vertices (vertex mode).
#include "vulkan/stages.h"

namespace qc::vk {

Status SolveRepresentatives::run(const MeshView& mesh, const GridSpec& grid, Representative mode,
                                 CellTable* cells) {
  dev_.set_stage("solve_representatives");
  const size_t nc = cells->cell_count();
  const size_t nv = mesh.vertex_count;
  cells->representatives.resize(3 * nc);
  cells->errors.resize(nc);
  cells->position_sums.assign(nc, QcCellSums{});
  if (nc == 0) return Status::success();
  if (cells->quadrics.size() != nc || cells->vertex_cell.size() != nv)
    return Status::error(StatusCode::kInvalidArgument,
                         "vulkan: solve_representatives: cell table not filled");
  if (Status s = dev_.bind_mesh(mesh); !s.ok()) return s;
  if (Status s = shared_.resident_cells(&dev_, *cells); !s.ok()) return s;
  if (Status s = dev_.upload(&shared_.quadrics, cells->quadrics.data(), nc * sizeof(QcCellQuadric));
      !s.ok())
    return s;
  if (Status s = dev_.upload(&shared_.sorted_keys, cells->keys.data(), nc * 8); !s.ok()) return s;
  if (Status s = dev_.ensure(&sums_, nc * sizeof(QcCellSums)); !s.ok()) return s;
  if (Status s = dev_.ensure(&reps_, nc * 12); !s.ok()) return s;
  if (Status s = dev_.ensure(&errors_, nc * 8); !s.ok()) return s;
  const bool vertex = mode == Representative::kVertex;
  if (vertex) {
    if (Status s = dev_.ensure(&best_key_, nc * 8); !s.ok()) return s;
    if (Status s = dev_.ensure(&best_vertex_, nc * 4); !s.ok()) return s;
  }
  QcVkPush pc = Device::push(grid);
  dev_.set_positions(&pc);
  pc.buf[QC_BUF_SOLVE_VERTEX_CELL] = shared_.vcell.address;
  pc.buf[QC_BUF_SOLVE_SUMS] = sums_.address;
  if (Status s = dev_.begin(); !s.ok()) return s;
  dev_.fill(sums_, 0, nc * sizeof(QcCellSums), 0);
  if (vertex) {
    dev_.fill(best_key_, 0, nc * 8, 0xffffffffu);
    dev_.fill(best_vertex_, 0, nc * 4, QC_VK_EMPTY);
  }
  dev_.barrier();
  dev_.dispatch(kPositionSums, pc, uint32_t(nv), dev_.run_length(kPositionSums));
  dev_.barrier();
  pc.buf[QC_BUF_SOLVE_QUADRICS] = shared_.quadrics.address;
  if (vertex) {
    pc.buf[QC_BUF_SOLVE_BEST_KEY] = best_key_.address;
    pc.buf[QC_BUF_SOLVE_BEST_VERTEX] = best_vertex_.address;
    dev_.dispatch(kVertexMinError, pc, uint32_t(nv));
    dev_.barrier();
    dev_.dispatch(kVertexPick, pc, uint32_t(nv));
    dev_.barrier();
    pc.buf[QC_BUF_SOLVE_REPRESENTATIVES] = reps_.address;
    pc.buf[QC_BUF_SOLVE_VERTEX_ERRORS] = errors_.address;
    dev_.dispatch(kVertexWrite, pc, uint32_t(nc));
  } else {
    pc.buf[QC_BUF_SOLVE_REPRESENTATIVES] = reps_.address;
    pc.buf[QC_BUF_SOLVE_KEYS] = shared_.sorted_keys.address;
    pc.buf[QC_BUF_SOLVE_ERRORS] = errors_.address;
    pc.arg = mode == Representative::kQuadric ? QC_SOLVE_QUADRIC : QC_SOLVE_MEAN;
    dev_.dispatch(kSolveCells, pc, uint32_t(nc));
  }
  if (Status s = dev_.submit(); !s.ok()) return s;
  dev_.download(cells->position_sums.data(), sums_, nc * sizeof(QcCellSums));
  dev_.download(cells->representatives.data(), reps_, nc * 12);
  dev_.download(cells->errors.data(), errors_, nc * 8);
  return Status::success();
}

}  // namespace qc::vk

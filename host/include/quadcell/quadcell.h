// quadcell: mesh simplification by vertex clustering with quadric error metrics.
//
// The public API. Everything a caller needs is in this header; nothing here
// includes a GPU header, and no exception crosses it: every entry point
// returns a Status.
//
// Data flow (host/simplify/simplify.cpp writes this order once):
//   read mesh -> bounds -> bin_vertices -> accumulate_quadrics
//     -> solve_representatives -> remap_filter_triangles -> dedupe_compact
//     -> write mesh
//
// Units: positions are in model units (whatever the file holds). Relative
// quantities (target_error, reported errors) are fractions of the diagonal of
// the input's axis-aligned bounding box.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace qc {

// ---------------------------------------------------------------- status

enum class StatusCode : int {
  kOk = 0,
  kInvalidArgument,  // bad option or option combination
  kIoError,          // file cannot be opened, read, written or renamed
  kParseError,       // file content is malformed (truncated, bad count, NaN, ...)
  kUnsupported,      // format or feature not supported
  kUnreachable,      // a target cannot be met (the message says what can)
  kBackendError,     // a compute backend failed (driver, device, kernel build)
  kOutOfMemory,
};

struct Status {
  StatusCode code = StatusCode::kOk;
  std::string message;  // one line, names the file and the problem where there is one

  bool ok() const { return code == StatusCode::kOk; }
  static Status success() { return {}; }
  static Status error(StatusCode c, std::string m) { return {c, std::move(m)}; }
};

// ---------------------------------------------------------------- meshes

// A triangle mesh as flat arrays. Optional attributes are either empty or hold
// exactly one entry per vertex.
struct Mesh {
  std::vector<float> positions;   // x y z per vertex
  std::vector<uint32_t> indices;  // 3 per triangle, each < vertex_count()
  std::vector<float> normals;     // optional: x y z per vertex
  std::vector<float> uvs;         // optional: u v per vertex
  std::vector<float> colors;      // optional: r g b a per vertex, each in [0, 1]

  size_t vertex_count() const { return positions.size() / 3; }
  size_t triangle_count() const { return indices.size() / 3; }
  bool has_normals() const { return !normals.empty(); }
  bool has_uvs() const { return !uvs.empty(); }
  bool has_colors() const { return !colors.empty(); }
};

// A non-owning view of a mesh, so callers with their own buffers need not copy.
// Optional pointers may be null.
struct MeshView {
  const float* positions = nullptr;  // 3 * vertex_count floats
  size_t vertex_count = 0;
  const uint32_t* indices = nullptr;  // 3 * triangle_count indices
  size_t triangle_count = 0;
  const float* normals = nullptr;  // 3 * vertex_count, or null
  const float* uvs = nullptr;      // 2 * vertex_count, or null
  const float* colors = nullptr;   // 4 * vertex_count, or null

  MeshView() = default;
  MeshView(const Mesh& m)  // NOLINT(google-explicit-constructor): a view of a Mesh is always safe
      : positions(m.positions.data()),
        vertex_count(m.vertex_count()),
        indices(m.indices.data()),
        triangle_count(m.triangle_count()),
        normals(m.has_normals() ? m.normals.data() : nullptr),
        uvs(m.has_uvs() ? m.uvs.data() : nullptr),
        colors(m.has_colors() ? m.colors.data() : nullptr) {}
};

// ---------------------------------------------------------------- options

enum class Representative {
  kQuadric,  // minimiser of the cell's summed quadric: a robust (pseudo-inverse)
             // solve about the cell's mean, clamped to the cell (Lindstrom 2000)
  kMean,     // mean position of the cell's input vertices
  kVertex,   // the cell's input vertex of least quadric error (meshoptimizer sloppy)
};

enum class Weight {
  kArea,      // plane quadric weighted by triangle area (Garland & Heckbert)
  kSqrtArea,  // weighted by sqrt(area): error scales linearly, better silhouettes
};

// How the octree's per-level quadrics are built (SimplifyOptions::octree_build).
enum class OctreeBuild {
  kExact,          // finest level accumulated, coarser levels sums of children: every level exact
  kProbabilistic,  // DeCoro & Tatarchuk's probabilistic octree: each vertex writes its quadrics
                   // to octree_writes hash-chosen levels of a fixed-capacity hash table of
                   // (level, cell) slots whose collisions merge; every level is a sample estimate
};

enum class Backend {
  kCpu,     // the reference path: plain C++ loops (SimplifyOptions::threads; 1 = single threaded)
  kOpenCL,  // OpenCL C kernels in kernels/
  kVulkan,  // GLSL compute shaders in shaders/
};

// How the grid size is chosen. Exactly one of grid / target_triangles /
// ratio / target_error is used; the first that is set wins in that order.

struct SimplifyOptions {
  // Cells along the longest bounding-box axis; cells are cubes. 1 .. 2^21.
  uint32_t grid = 0;
  // Output triangle count to aim for (after duplicate removal). The grid is
  // searched so the result is within target_tolerance of it where a grid can
  // reach it; otherwise the closest result is returned, with
  // SimplifyStats::target_met false and target_note saying what was reached.
  uint64_t target_triangles = 0;
  // Fraction of the input triangle count to aim for, in (0, 1].
  double ratio = 0.0;
  // Largest tolerated cell error: sqrt(weighted mean squared plane distance of
  // a cell's triangles to its representative), relative to the bbox diagonal.
  // The coarsest grid meeting it is chosen. > 0.
  double target_error = 0.0;
  // Accepted relative deviation from target_triangles.
  double target_tolerance = 0.05;

  Representative representative = Representative::kQuadric;
  Weight weight = Weight::kArea;
  Backend backend = Backend::kCpu;
  std::string
      device;  // backend device: index or name substring; empty = first GPU, else first device
  // Drop a triangle whose opposite-winding twin was already emitted. Off by
  // default: renderers that cull back faces need both sides of a thin sheet.
  bool drop_opposite = false;
  // Carry normals (re-normalised), uvs and colours: area-weighted cell means.
  bool keep_attributes = true;
  // Multiphase simplification (Garland & Shaffer 2002), with a count target
  // (target_triangles or ratio) on the uniform grid: cluster to
  // multiphase_factor times the target, then quadric edge collapses seeded
  // with the cells' quadrics (host/collapse) finish at the exact count
  // (one above where only two-triangle collapses remain). Manifold stays
  // manifold; borders are kept. Not with the octree or LOD chains yet.
  bool multiphase = false;
  double multiphase_factor = 3.0;  // > 1
  // Octree clustering (DeCoro & Tatarchuk 2007): quadrics for every level
  // 1..max_depth from one accumulation; target_error makes each region stop
  // at the coarsest cell within it (adaptive), target_triangles / ratio
  // search that threshold over the built tree (within 1% where the tree can
  // express it). grid is not used with the octree.
  bool octree = false;
  uint32_t max_depth = 10;  // finest level: 2^max_depth cells per axis, 1 .. 21
  OctreeBuild octree_build = OctreeBuild::kExact;  // measured the better default (docs/octree.md)
  // kProbabilistic: hash slots, a power of two (0: 4x the sampled cells,
  // rounded up), and how many of the levels 1..max_depth each vertex writes
  // (1 .. max_depth; max_depth with no collisions reproduces the exact build).
  uint64_t octree_capacity = 0;
  uint32_t octree_writes = 1;
  // Count targets (target_triangles / ratio), in-core, no focus: rounds of
  // measured refinement of the cut (octree/octree_refine.h): each measures
  // the two-sided error, splits the cells where it is largest and merges
  // the cheapest elsewhere, kept only if neither mean nor max gets worse.
  // 0: the threshold cut alone. Inputs over 256K (2^18) triangles run a
  // quarter of the rounds (at least 1): every candidate there re-filters
  // all the input's triangles several times while its count is fitted.
  // Inputs over 4M (2^22) take the threshold cut: there the
  // rounds cost several builds' time and give no gain (docs/octree.md#cost).
  uint32_t octree_refine = 8;
  // With octree_refine: frames tried, each its own build (the uniform
  // grid's, and copies shifted by j/frames of a cell); the one whose result
  // beats the uniform grid's measured error by the most is kept. 0: 16 for
  // inputs up to 32K (2^15) triangles, 3 up to 256K (2^18), 1 above (each
  // frame costs a build and its measurements).
  uint32_t octree_frames = 0;
  // View-dependent cuts: the error threshold scales with distance from
  // `focus` (model units): target_error at focus_falloff x bbox diagonal,
  // proportionally finer nearer (down to 1/8) and coarser farther.
  bool has_focus = false;
  float focus[3] = {0, 0, 0};
  double focus_falloff = 0.25;

  // Triangles per accumulation chunk (the streaming path uses the same
  // accumulation; in-core runs use it to bound temporary memory). > 0.
  size_t chunk_triangles = size_t(1) << 20;
  // Threads of the CPU backend's stages and of the bounds pass: 0 = every
  // core, 1 = the single-threaded reference. The result is the same bits
  // for any count.
  unsigned threads = 0;
};

// ---------------------------------------------------------------- stats

struct StageTime {
  std::string stage;  // stage name as in the pipeline, e.g. "accumulate_quadrics"
  double seconds = 0.0;
};

// SimplifyStats::octree: what an octree run built, cut and refined.
struct OctreeStats {
  // The finest level, the coarsest and finest levels the cut used, the
  // error threshold it used (relative to the diagonal), the tree's memory.
  uint32_t depth = 0, level_min = 0, level_max = 0;
  double threshold = 0.0;
  uint64_t bytes = 0;
  // How it was built ("exact" / "probabilistic"), the largest transient
  // quadric storage of the build, and for the probabilistic build: hash
  // slots, (level, cell) pairs written, cells whose slot another written
  // cell shares (their quadrics merged), and cells of levels 1..depth no
  // vertex wrote (cuts refine past them).
  std::string build;
  uint64_t build_bytes = 0, slots = 0, written_cells = 0, collided_cells = 0, unsampled_cells = 0;
  // Measured refinement (octree_refine): measurements made, rounds kept, and
  // the two-sided error (relative to the diagonal) before and after.
  uint32_t refine_measurements = 0, refine_accepted = 0;
  double refine_start_mean = 0, refine_start_max = 0;
  double refine_mean = 0, refine_max = 0;
  double uniform_mean = 0, uniform_max = 0;  // the uniform grid's, measured alike
  uint32_t frames = 0, frame = 0;            // frames tried, the one kept
};

// SimplifyStats::stream: how a streamed run read its input. Passes over the
// triangles (the bounds pass, one per grid the search evaluated, the final
// one), complete reads of the input file among them (the others read a
// spool of indices), the largest chunk buffer, the vertex data held in
// memory, and how the input was read.
struct StreamStats {
  uint32_t input_passes = 0;
  uint32_t input_file_reads = 0;
  uint64_t peak_chunk_bytes = 0;
  uint64_t staged_vertex_bytes = 0;
  std::string input_mode;
};

struct SimplifyStats {
  uint64_t input_vertices = 0;
  uint64_t input_triangles = 0;
  uint64_t output_vertices = 0;
  uint64_t output_triangles = 0;
  uint32_t grid[3] = {0, 0, 0};  // cells per axis
  double cell_size = 0.0;  // cell edge, model units (a target search may pick fractional grids)
  uint64_t occupied_cells = 0;       // cells holding at least one referenced vertex
  uint64_t zero_area_triangles = 0;  // input triangles with no area (no quadric)
  uint64_t dropped_degenerate = 0;   // corners in fewer than 3 distinct cells
  uint64_t dropped_duplicate = 0;    // same cells, same winding as an earlier one
  uint64_t dropped_opposite = 0;     // opposite twin of an earlier one (drop_opposite)
  uint32_t grid_searches = 0;        // grids evaluated to meet a target
  bool target_met = true;            // false: the closest reachable result was returned
  std::string target_note;           // why a target was not met, and what was reached
  double max_cell_error = 0.0;       // relative to bbox diagonal (see target_error)
  double bbox_min[3] = {0, 0, 0};
  double bbox_max[3] = {0, 0, 0};
  std::string backend;
  std::vector<StageTime> stage_times;  // in pipeline order
  double total_seconds = 0.0;
  OctreeStats octree;  // octree runs only
  // Multiphase runs only: the clustering's triangles, and the collapses
  // made (refused ones: a normal would flip, or the link condition).
  struct Multiphase {
    uint64_t clustered_triangles = 0;
    uint64_t collapses = 0, refused_flip = 0, refused_link = 0;
  } multiphase;
  StreamStats stream;  // simplify_stream only
};

// ---------------------------------------------------------------- entry points

// Simplifies `input` into `output` (replaced). `stats` may be null.
Status simplify(const MeshView& input, const SimplifyOptions& options, Mesh* output,
                SimplifyStats* stats);

// The checks simplify() and simplify_stream() start with, on the options
// alone, so a caller can refuse them before reading a mesh: sizes out of
// range, and values whose tables cannot be allocated on this machine (an
// octree capacity past its memory).
Status check_options(const SimplifyOptions& options);

// Starts the backend options.backend names (on options.device): the OpenCL
// context and programs, or the Vulkan instance, device and pipelines, which
// take a few tenths of a second on first use in a process
// (docs/performance.md#device-backend-start-up). The next simplify() then finds it
// ready. Optional: simplify() starts it itself when needed. Meant to run on
// another thread while the input is read (the CLI does); an error here
// (no device) is reported again by simplify().
Status prepare_backend(const SimplifyOptions& options);

// A chain of levels of detail from one accumulation (an octree is built
// once; each target is a cut of it): lods[i] gets about targets[i]
// triangles. options.octree is implied; its size fields are ignored.
Status simplify_lods(const MeshView& input, const SimplifyOptions& options,
                     const std::vector<uint64_t>& targets, std::vector<Mesh>* lods,
                     std::vector<SimplifyStats>* stats);

// ---------------------------------------------------------------- streaming
//
// Out-of-core simplification (Lindstrom 2000): the input file is read a
// bounded chunk of triangles at a time, pass after pass; memory grows with
// the vertices (positions 12 B and a cell index 4 B each, or a memory map
// of the file's vertex block) and the output, never with the triangles.
// The result is the in-core result at the same options, bit for bit.
// Formats: PLY (any encoding), OBJ, STL, each plain or .gz/.bz2; "-" is
// standard input (format sniffed). See host/stream/triangle_stream.h.

struct StreamOptions {
  size_t chunk_triangles = size_t(1)
                           << 20;  // triangles per chunk, >= 1 (a polygon's fan is never split)
  bool progress = false;           // a progress line on stderr
  // The grid's box instead of the referenced vertices' box (every
  // referenced vertex must lie inside it). The grid then differs from the
  // in-core run's unless the box equals the mesh's bounding box.
  bool have_bounds = false;
  float bounds_min[3] = {0, 0, 0}, bounds_max[3] = {0, 0, 0};
};

// Whether simplify_stream can read `path` (by its extension, or "-" for
// standard input): PLY, OBJ and STL, plain or compressed.
bool can_stream(const std::string& path);

// Simplifies the mesh file at `path` by streaming it; options as simplify()
// (grid, target_triangles, ratio, target_error, octree: each extra grid a
// search evaluates is one more pass over the triangles).
Status simplify_stream(const std::string& path, const SimplifyOptions& options,
                       const StreamOptions& stream, Mesh* output, SimplifyStats* stats);

// Reads a mesh; the format follows the extension (.ply .obj .off .stl .gltf
// .glb, and .ply/.obj/.off/.stl with .gz or .bz2). Errors name the file.
Status read_mesh(const std::string& path, Mesh* mesh);

enum class WriteFormat { kFromExtension, kPlyBinary, kPlyAscii, kObj, kStl };

// Writes a mesh; the format follows the extension (.ply = binary PLY unless
// format says kPlyAscii; .obj; .stl binary), as write_file writes a file:
// a failure leaves no partial file.
Status write_mesh(const std::string& path, const MeshView& mesh,
                  WriteFormat format = WriteFormat::kFromExtension);
// Several meshes as one set (a chain of levels of detail): every file is
// written to its temporary first, and renamed into place only once all are
// complete, so a failure (a full disk at the third file) leaves none of the
// set and every earlier file as it was. paths[i] gets meshes[i].
Status write_meshes(const std::vector<std::string>& paths, const std::vector<MeshView>& meshes,
                    WriteFormat format = WriteFormat::kFromExtension);
// What write_mesh would refuse before writing (the extension, the folder,
// the kind of destination: check_output_path), for checking before the work.
Status check_mesh_output(const std::string& path, WriteFormat format = WriteFormat::kFromExtension);

// Writes a chain of LODs as one glTF 2.0 file (.gltf with the buffer
// embedded, or .glb) using the MSFT_lod extension: one node per level, the
// first (finest) in the scene listing the others, each with its own mesh
// (positions, indices, and normals / uvs / colours when present). Written
// under a temporary name and renamed when complete.
Status write_gltf_lods(const std::string& path, const std::vector<Mesh>& lods);

// Every file quadcell writes goes one way: to a temporary created with
// O_EXCL beside the destination, renamed into place when every write has
// succeeded; an existing character device or FIFO (/dev/null, a pipe) is
// written into instead, and any other non-regular destination is refused.
// A failure leaves only what was there before.
Status write_file(const std::string& path, std::string_view bytes);
// Whether `path` can be written as an output (its folder exists and is
// writable; an existing destination is a regular file, a device or a FIFO):
// for checking before the work, not after.
Status check_output_path(const std::string& path);
// Whether a and b name the same existing file (device and inode), however
// spelled.
bool same_file(const std::string& a, const std::string& b);
// Removes every output temporary still open in this process.
// Async-signal-safe: for a program's SIGINT/SIGTERM handler (the library
// installs none).
void remove_output_temporaries();

// Topology and content facts, for `quadcell info`.
struct MeshInfo {
  uint64_t vertices = 0;
  uint64_t triangles = 0;
  double bbox_min[3] = {0, 0, 0};
  double bbox_max[3] = {0, 0, 0};
  bool has_normals = false, has_uvs = false, has_colors = false;
  uint64_t unreferenced_vertices = 0;
  uint64_t boundary_edges = 0;      // undirected edges used by exactly one triangle
  uint64_t non_manifold_edges = 0;  // undirected edges used by three or more triangles
  uint64_t components = 0;          // connected by shared vertices
  uint64_t duplicate_faces = 0;     // same vertex set as an earlier face (either winding)
  uint64_t zero_area_faces = 0;     // repeated index or collinear corners
};

MeshInfo mesh_info(const MeshView& mesh);

// A count with its thousands grouped, for messages: 1234567 -> "1,234,567".
std::string format_count(uint64_t n);

// Synthetic test meshes: an over-tessellated closed isosurface (a bumpy
// blob, as marching cubes produce from a scan volume), with about
// `target_triangles` triangles, shared vertices, coherent (scan-like) order.
struct GenerateOptions {
  uint64_t target_triangles = 1000000;  // >= 100
  uint32_t seed = 1;                    // shape variation; same seed, same mesh
};
Status generate_mesh(const GenerateOptions& options, Mesh* mesh);

const char* backend_name(Backend b);

// Process-wide driver settings that must be made before any thread starts
// (PoCL's device list, so that small dedupes can run on its one-thread
// device beside the thread pool). Call it first thing in main; a program
// that does not still gets every backend. The tool calls it.
void prepare_device_drivers();

// The devices `backend` (kOpenCL or kVulkan) can run on, with their limits,
// as text: the names and indices SimplifyOptions::device accepts.
// kUnsupported when that backend is not built in; kBackendError (one line)
// when it finds no platform, driver or device.
Status describe_devices(Backend backend, std::string* text);
const char* version();

}  // namespace qc

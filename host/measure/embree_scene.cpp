#include "measure/embree_scene.h"

#include <embree3/rtcore.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <mutex>
#include <string>

namespace qc {

// ---------------------------------------------------------------- device

// Embree reports failures through a callback, not return values; the
// message of the last failure on this thread is kept for the Status.
namespace {
thread_local std::string g_last_embree_error;

void on_embree_error(void*, RTCError code, const char* message) {
  g_last_embree_error =
      "Embree error " + std::to_string(int(code)) + ": " + (message ? message : "");
}
}  // namespace

class EmbreeDevice {
 public:
  RTCDevice handle = nullptr;
  ~EmbreeDevice() {
    if (handle) rtcReleaseDevice(handle);
  }

  // The process's device, created on first use and released with the last
  // scene (not at exit, where Embree's task system may already be gone).
  static std::shared_ptr<EmbreeDevice> get(std::string* error) {
    static std::mutex mutex;
    static std::weak_ptr<EmbreeDevice> cache;
    std::lock_guard<std::mutex> lock(mutex);
    if (auto d = cache.lock()) return d;
    auto d = std::make_shared<EmbreeDevice>();
    g_last_embree_error.clear();
    d->handle = rtcNewDevice("verbose=0");
    if (!d->handle) {
      // A failed rtcNewDevice leaves its error on the null device.
      if (rtcGetDeviceError(nullptr) == RTC_ERROR_OUT_OF_MEMORY)
        *error = "out of memory while starting Embree";
      else
        *error = "cannot create an Embree device: " + (g_last_embree_error.empty()
                                                           ? std::string("rtcNewDevice failed")
                                                           : g_last_embree_error);
      return nullptr;
    }
    rtcSetDeviceErrorFunction(d->handle, on_embree_error, nullptr);
    cache = d;
    return d;
  }
};

// ---------------------------------------------------------------- scene

struct EmbreeScene::Impl {
  RTCScene scene = nullptr;
  const float* positions = nullptr;   // Embree's vertex buffer: x y z per vertex
  const uint32_t* indices = nullptr;  // Embree's index buffer: 3 per scene primitive
  ~Impl() {
    if (scene) rtcReleaseScene(scene);
  }
};

bool degenerate_triangle(const float* a, const float* b, const float* c) {
  for (int k = 0; k < 3; ++k)
    if (!std::isfinite(a[k]) || !std::isfinite(b[k]) || !std::isfinite(c[k])) return true;
  double e1[3], e2[3], e3[3];
  for (int k = 0; k < 3; ++k) {
    e1[k] = double(b[k]) - a[k];
    e2[k] = double(c[k]) - a[k];
    e3[k] = double(c[k]) - b[k];
  }
  const double n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
                       e1[0] * e2[1] - e1[1] * e2[0]};
  const double n2 = n[0] * n[0] + n[1] * n[1] + n[2] * n[2];
  auto len2 = [](const double* v) { return v[0] * v[0] + v[1] * v[1] + v[2] * v[2]; };
  const double longest2 = std::max(len2(e1), std::max(len2(e2), len2(e3)));
  // |e1 x e2| = 2 area; relative to the longest edge squared it is the
  // sine-like shape factor. Float corners carry ~1e-7 relative error, so a
  // factor below 1e-12 is collinear corners, not a real sliver.
  return !(n2 > 1e-24 * longest2 * longest2);
}

Status EmbreeScene::build(const MeshView& mesh, std::unique_ptr<EmbreeScene>* out) {
  std::unique_ptr<EmbreeScene> s(new EmbreeScene());
  std::string error;
  s->device_ = EmbreeDevice::get(&error);
  if (!s->device_) return Status::error(StatusCode::kBackendError, error);
  s->impl_ = std::make_unique<Impl>();

  const float* P = mesh.positions;
  s->original_.reserve(mesh.triangle_count);
  for (size_t t = 0; t < mesh.triangle_count; ++t) {
    const uint32_t* tri = mesh.indices + 3 * t;
    for (int k = 0; k < 3; ++k)
      if (tri[k] >= mesh.vertex_count)
        return Status::error(StatusCode::kInvalidArgument,
                             "triangle " + std::to_string(t) + ": vertex index " +
                                 std::to_string(tri[k]) + " out of range");
    if (tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2] ||
        degenerate_triangle(P + 3 * tri[0], P + 3 * tri[1], P + 3 * tri[2])) {
      ++s->skipped_;
      continue;
    }
    s->original_.push_back(uint32_t(t));
  }

  RTCDevice device = s->device_->handle;
  g_last_embree_error.clear();
  auto embree_failed = [&](const char* what) {
    return Status::error(
        StatusCode::kBackendError,
        std::string(what) + ": " + (g_last_embree_error.empty() ? "failed" : g_last_embree_error));
  };
  s->impl_->scene = rtcNewScene(device);
  if (!s->impl_->scene) return embree_failed("rtcNewScene");
  if (s->original_.empty()) {  // an empty committed scene answers every query with a miss
    rtcCommitScene(s->impl_->scene);
    return g_last_embree_error.empty() ? (*out = std::move(s), Status::success())
                                       : embree_failed("rtcCommitScene");
  }

  RTCGeometry geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
  if (!geom) return embree_failed("rtcNewGeometry");
  // Embree-owned buffers: Embree pads them for its vector loads, and the
  // closest-point callback reads corners from the same memory.
  auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0,
                                                         RTC_FORMAT_FLOAT3, 3 * sizeof(float),
                                                         std::max<size_t>(mesh.vertex_count, 1)));
  auto* ib = static_cast<uint32_t*>(rtcSetNewGeometryBuffer(
      geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(uint32_t), s->original_.size()));
  if (!vb || !ib) {
    rtcReleaseGeometry(geom);
    return embree_failed("rtcSetNewGeometryBuffer");
  }
  // Non-finite coordinates only occur in skipped triangles; zero them so
  // Embree's bounds stay finite.
  for (size_t i = 0; i < 3 * mesh.vertex_count; ++i) vb[i] = std::isfinite(P[i]) ? P[i] : 0.0f;
  for (size_t p = 0; p < s->original_.size(); ++p)
    for (int k = 0; k < 3; ++k) ib[3 * p + k] = mesh.indices[3 * size_t(s->original_[p]) + k];
  rtcCommitGeometry(geom);
  rtcAttachGeometry(s->impl_->scene, geom);
  rtcReleaseGeometry(geom);  // the scene holds it
  rtcCommitScene(s->impl_->scene);
  if (!g_last_embree_error.empty()) return embree_failed("rtcCommitScene");
  s->impl_->positions = vb;
  float extent = 0.0f;  // largest |coordinate| of a corner in the scene
  for (size_t i = 0; i < 3 * s->original_.size(); ++i)
    for (int c = 0; c < 3; ++c) extent = std::max(extent, std::abs(vb[3 * size_t(ib[i]) + c]));
  s->slack_ = std::max(extent * 1e-6f, std::numeric_limits<float>::min());
  s->impl_->indices = ib;
  *out = std::move(s);
  return Status::success();
}

EmbreeScene::~EmbreeScene() = default;

// ---------------------------------------------------------------- closest point

namespace {

// Closest point to p on triangle (a, b, c), in double: Ericson, Real-Time
// Collision Detection, 5.1.5 (Voronoi regions of the corners, edges, face).
// Every division is guarded by its region test, and the scene holds no
// degenerate triangle, so no division is by zero.
void closest_on_triangle(const double p[3], const double a[3], const double b[3], const double c[3],
                         double q[3]) {
  auto dot = [](const double* x, const double* y) {
    return x[0] * y[0] + x[1] * y[1] + x[2] * y[2];
  };
  double ab[3], ac[3], ap[3];
  for (int k = 0; k < 3; ++k) {
    ab[k] = b[k] - a[k];
    ac[k] = c[k] - a[k];
    ap[k] = p[k] - a[k];
  }
  const double d1 = dot(ab, ap), d2 = dot(ac, ap);
  if (d1 <= 0 && d2 <= 0) {
    for (int k = 0; k < 3; ++k) q[k] = a[k];
    return;
  }
  double bp[3];
  for (int k = 0; k < 3; ++k) bp[k] = p[k] - b[k];
  const double d3 = dot(ab, bp), d4 = dot(ac, bp);
  if (d3 >= 0 && d4 <= d3) {
    for (int k = 0; k < 3; ++k) q[k] = b[k];
    return;
  }
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double v = d1 / (d1 - d3);
    for (int k = 0; k < 3; ++k) q[k] = a[k] + v * ab[k];
    return;
  }
  double cp[3];
  for (int k = 0; k < 3; ++k) cp[k] = p[k] - c[k];
  const double d5 = dot(ab, cp), d6 = dot(ac, cp);
  if (d6 >= 0 && d5 <= d6) {
    for (int k = 0; k < 3; ++k) q[k] = c[k];
    return;
  }
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double w = d2 / (d2 - d6);
    for (int k = 0; k < 3; ++k) q[k] = a[k] + w * ac[k];
    return;
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    for (int k = 0; k < 3; ++k) q[k] = b[k] + w * (c[k] - b[k]);
    return;
  }
  const double denom = 1.0 / (va + vb + vc);
  const double v = vb * denom, w = vc * denom;
  for (int k = 0; k < 3; ++k) q[k] = a[k] + ab[k] * v + ac[k] * w;
}

struct QueryState {
  const EmbreeScene::Impl* impl;
  double p[3];
  double best_d2;
  double best[3];
  unsigned best_prim;
};

bool closest_point_callback(RTCPointQueryFunctionArguments* args) {
  auto* st = static_cast<QueryState*>(args->userPtr);
  const uint32_t* tri = st->impl->indices + 3 * size_t(args->primID);
  const float* P = st->impl->positions;
  double a[3], b[3], c[3], q[3];
  for (int k = 0; k < 3; ++k) {
    a[k] = P[3 * size_t(tri[0]) + k];
    b[k] = P[3 * size_t(tri[1]) + k];
    c[k] = P[3 * size_t(tri[2]) + k];
  }
  closest_on_triangle(st->p, a, b, c, q);
  const double dx = q[0] - st->p[0], dy = q[1] - st->p[1], dz = q[2] - st->p[2];
  const double d2 = dx * dx + dy * dy + dz * dz;
  if (!(d2 < st->best_d2)) return false;
  st->best_d2 = d2;
  for (int k = 0; k < 3; ++k) st->best[k] = q[k];
  st->best_prim = args->primID;
  // Shrinking the radius prunes the rest of the traversal. Rounded up so
  // float rounding can never cut off the winner itself.
  const float r = std::nextafter(float(std::sqrt(d2)), std::numeric_limits<float>::infinity());
  if (r < args->query->radius) {
    args->query->radius = r;
    return true;
  }
  return false;
}

}  // namespace

bool EmbreeScene::closest_point(const float p[3], float bound, Closest* out) const {
  if (original_.empty()) return false;
  QueryState st{
      impl_.get(), {p[0], p[1], p[2]}, std::numeric_limits<double>::infinity(), {0, 0, 0}, 0};
  // The bound is widened so that rounding cannot exclude the winner: 1e-4
  // relative for Embree's float sphere-box tests, and slack_ (above float
  // rounding of a coordinate) since a bound measured to a float-rounded
  // closest point may undercut the true distance by that much. If it still
  // finds nothing, search unbounded.
  float radius =
      std::isfinite(bound) ? bound * 1.0001f + slack_ : std::numeric_limits<float>::infinity();
  for (int attempt = 0; attempt < 2; ++attempt) {
    RTCPointQuery query;
    query.x = p[0];
    query.y = p[1];
    query.z = p[2];
    query.time = 0.0f;
    query.radius = radius;
    RTCPointQueryContext context;
    rtcInitPointQueryContext(&context);
    rtcPointQuery(impl_->scene, &query, &context, closest_point_callback, &st);
    if (std::isfinite(st.best_d2)) break;
    radius = std::numeric_limits<float>::infinity();
  }
  if (!std::isfinite(st.best_d2)) return false;
  for (int k = 0; k < 3; ++k) out->point[k] = float(st.best[k]);
  out->distance = std::sqrt(st.best_d2);
  out->triangle = original_[st.best_prim];
  return true;
}

// ---------------------------------------------------------------- rays

bool EmbreeScene::intersect(const float org[3], const float dir[3], Hit* out) const {
  if (original_.empty()) return false;
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRayHit rh;
  rh.ray.org_x = org[0];
  rh.ray.org_y = org[1];
  rh.ray.org_z = org[2];
  rh.ray.dir_x = dir[0];
  rh.ray.dir_y = dir[1];
  rh.ray.dir_z = dir[2];
  rh.ray.tnear = 0.0f;
  rh.ray.tfar = std::numeric_limits<float>::infinity();
  rh.ray.time = 0.0f;
  rh.ray.mask = 0xFFFFFFFFu;
  rh.ray.id = 0;
  rh.ray.flags = 0;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(impl_->scene, &context, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return false;
  out->t = rh.ray.tfar;
  out->triangle = original_[rh.hit.primID];
  out->u = rh.hit.u;
  out->v = rh.hit.v;
  out->normal[0] = rh.hit.Ng_x;
  out->normal[1] = rh.hit.Ng_y;
  out->normal[2] = rh.hit.Ng_z;
  return true;
}

}  // namespace qc

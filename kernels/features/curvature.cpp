#include "features/curvature.h"

#include <algorithm>
#include <cmath>

#include <glm/geometric.hpp>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace hardline {

namespace {

constexpr size_t kGrain = 2048;

// LDL^T solve of a small symmetric positive-definite system (lower triangle of A used);
// false when A is not positive definite (a degenerate face), like trimesh2's ldltdc.
template <int N>
bool ldlt_solve(const float A[N][N], float b[N]) {
  float L[N][N] = {}, D[N];
  for (int i = 0; i < N; ++i) {
    for (int j = 0; j < i; ++j) {
      float s = A[i][j];
      for (int k = 0; k < j; ++k) s -= L[i][k] * L[j][k] * D[k];
      L[i][j] = s / D[j];
    }
    float d = A[i][i];
    for (int k = 0; k < i; ++k) d -= L[i][k] * L[i][k] * D[k];
    if (!(d > 0.0f) || !std::isfinite(d)) return false;
    D[i] = d;
  }
  for (int i = 0; i < N; ++i)
    for (int k = 0; k < i; ++k) b[i] -= L[i][k] * b[k];
  for (int i = 0; i < N; ++i) b[i] /= D[i];
  for (int i = N - 1; i >= 0; --i)
    for (int k = i + 1; k < N; ++k) b[i] -= L[k][i] * b[k];
  return true;
}

// Rotates the frame (u, v) rigidly so that its normal u x v becomes new_norm, about the axis
// perpendicular to both normals (Rusinkiewicz 2004, §3: tensors from neighbouring tangent
// planes are compared after this rotation).
void rotate_frame(const glm::vec3& old_u, const glm::vec3& old_v, const glm::vec3& new_norm, glm::vec3& new_u,
                  glm::vec3& new_v) {
  new_u = old_u;
  new_v = old_v;
  const glm::vec3 old_norm = glm::cross(old_u, old_v);
  const float ndot = glm::dot(old_norm, new_norm);
  if (ndot <= -1.0f) {
    new_u = -new_u;
    new_v = -new_v;
    return;
  }
  const glm::vec3 perp_old = new_norm - ndot * old_norm;
  const glm::vec3 dperp = (old_norm + new_norm) / (1.0f + ndot);
  new_u -= dperp * glm::dot(new_u, perp_old);
  new_v -= dperp * glm::dot(new_v, perp_old);
}

// Re-expresses the second fundamental form (ku, kuv, kv) given in frame (ou, ov) in frame (nu, nv).
void project_tensor(const glm::vec3& ou, const glm::vec3& ov, float ku, float kuv, float kv, const glm::vec3& nu,
                    const glm::vec3& nv, float& out_ku, float& out_kuv, float& out_kv) {
  glm::vec3 ru, rv;
  rotate_frame(nu, nv, glm::cross(ou, ov), ru, rv);
  const float u1 = glm::dot(ru, ou), v1 = glm::dot(ru, ov);
  const float u2 = glm::dot(rv, ou), v2 = glm::dot(rv, ov);
  out_ku = ku * u1 * u1 + kuv * (2.0f * u1 * v1) + kv * v1 * v1;
  out_kuv = ku * u1 * u2 + kuv * (u1 * v2 + u2 * v1) + kv * v1 * v2;
  out_kv = ku * u2 * u2 + kuv * (2.0f * u2 * v2) + kv * v2 * v2;
}

// The same for the symmetric third-order tensor C = {C111, C112, C122, C222}.
glm::vec4 project_dtensor(const glm::vec3& ou, const glm::vec3& ov, const glm::vec4& c, const glm::vec3& nu,
                          const glm::vec3& nv) {
  glm::vec3 ru, rv;
  rotate_frame(nu, nv, glm::cross(ou, ov), ru, rv);
  const float u1 = glm::dot(ru, ou), v1 = glm::dot(ru, ov);
  const float u2 = glm::dot(rv, ou), v2 = glm::dot(rv, ov);
  glm::vec4 r;
  r[0] = c[0] * u1 * u1 * u1 + c[1] * 3.0f * u1 * u1 * v1 + c[2] * 3.0f * u1 * v1 * v1 + c[3] * v1 * v1 * v1;
  r[1] = c[0] * u1 * u1 * u2 + c[1] * (u1 * u1 * v2 + 2.0f * u2 * u1 * v1) + c[2] * (u2 * v1 * v1 + 2.0f * u1 * v1 * v2) +
         c[3] * v1 * v1 * v2;
  r[2] = c[0] * u1 * u2 * u2 + c[1] * (u2 * u2 * v1 + 2.0f * u1 * u2 * v2) + c[2] * (u1 * v2 * v2 + 2.0f * u2 * v2 * v1) +
         c[3] * v1 * v2 * v2;
  r[3] = c[0] * u2 * u2 * u2 + c[1] * 3.0f * u2 * u2 * v2 + c[2] * 3.0f * u2 * v2 * v2 + c[3] * v2 * v2 * v2;
  return r;
}

// Principal curvatures and directions of (ku, kuv, kv) in frame (u, v), in the tangent
// plane of `normal`; one Jacobi rotation, k1 the larger in magnitude (trimesh2's order).
void diagonalize(const glm::vec3& u, const glm::vec3& v, float ku, float kuv, float kv, const glm::vec3& normal,
                 glm::vec3& d1, glm::vec3& d2, float& k1, float& k2) {
  glm::vec3 ru, rv;
  rotate_frame(u, v, normal, ru, rv);
  float c = 1.0f, s = 0.0f, tt = 0.0f;
  if (kuv != 0.0f) {
    const float h = 0.5f * (kv - ku) / kuv;
    tt = h < 0.0f ? 1.0f / (h - std::sqrt(1.0f + h * h)) : 1.0f / (h + std::sqrt(1.0f + h * h));
    c = 1.0f / std::sqrt(1.0f + tt * tt);
    s = tt * c;
  }
  k1 = ku - tt * kuv;
  k2 = kv + tt * kuv;
  if (std::fabs(k1) >= std::fabs(k2)) {
    d1 = c * ru - s * rv;
  } else {
    std::swap(k1, k2);
    d1 = s * ru + c * rv;
  }
  d2 = glm::cross(normal, d1);
}

// Face frame: t along edge 0, b in the face plane (trimesh2's N-T-B per face).
struct FaceFrame {
  glm::vec3 e[3];
  glm::vec3 t, b;
};
FaceFrame face_frame(const FeatureMesh& m, const glm::uvec3& f) {
  FaceFrame fr;
  const glm::vec3& p0 = m.positions[f.x];
  const glm::vec3& p1 = m.positions[f.y];
  const glm::vec3& p2 = m.positions[f.z];
  fr.e[0] = p2 - p1;
  fr.e[1] = p0 - p2;
  fr.e[2] = p1 - p0;
  fr.t = glm::normalize(fr.e[0]);
  const glm::vec3 n = glm::cross(fr.e[0], fr.e[1]);
  fr.b = glm::normalize(glm::cross(n, fr.t));
  return fr;
}

struct FaceTensor {
  glm::vec3 t, b;
  glm::vec4 k;  // (ku, kuv, kv, -) or C; k.w unused for the curvature pass
  bool ok = false;
};

}  // namespace

float feature_size(const FeatureMesh& mesh, const CurvatureField& curv) {
  std::vector<float> samples;
  samples.reserve(curv.k1.size() * 2);
  for (size_t v = 0; v < curv.k1.size(); ++v) {
    if (mesh.vf_begin[v] == mesh.vf_begin[v + 1]) continue;  // unreferenced vertex
    samples.push_back(std::fabs(curv.k1[v]));
    samples.push_back(std::fabs(curv.k2[v]));
  }
  const float max_size = 0.05f * mesh.radius;
  if (samples.empty()) return max_size;
  // rtsc samples 500 vertices at random; all of them give the same percentile, deterministically.
  const size_t which = size_t(0.1 * double(samples.size()));
  std::nth_element(samples.begin(), samples.begin() + which, samples.end());
  const float k = samples[which];
  return k > 0.0f ? std::min(0.01f / k, max_size) : max_size;
}

CurvatureField compute_curvature(const FeatureMesh& m) {
  const size_t nv = m.vertex_count(), nf = m.face_count();
  CurvatureField c;
  c.k1.assign(nv, 0.0f);
  c.k2.assign(nv, 0.0f);
  c.dir1.resize(nv);
  c.dir2.resize(nv);
  c.dcurv.assign(nv, glm::vec4(0.0f));

  // An initial tangent frame per vertex: an edge of its first face, made perpendicular to n.
  tbb::parallel_for(tbb::blocked_range<size_t>(0, nv, kGrain), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t v = r.begin(); v < r.end(); ++v) {
      const glm::vec3& n = m.normals[v];
      glm::vec3 e(1.0f, 0.0f, 0.0f);
      if (m.vf_begin[v] < m.vf_begin[v + 1]) {
        const glm::uvec3 f = m.faces[m.vf_face[m.vf_begin[v]]];
        const int j = m.vf_corner[m.vf_begin[v]];
        e = m.positions[f[(j + 1) % 3]] - m.positions[f[j]];
      }
      glm::vec3 d1 = glm::cross(e, n);
      float len = glm::length(d1);
      if (!(len > 1e-20f)) {  // edge along the normal: any perpendicular will do
        d1 = glm::cross(std::fabs(n.x) < 0.9f ? glm::vec3(1, 0, 0) : glm::vec3(0, 1, 0), n);
        len = glm::length(d1);
      }
      c.dir1[v] = d1 / len;
      c.dir2[v] = glm::cross(n, c.dir1[v]);
    }
  });

  // Per face: the second fundamental form that best maps the edges to the differences of
  // the vertex normals along them (least squares, 3 unknowns, 6 equations).
  std::vector<FaceTensor> ft(nf);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, nf, kGrain), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t i = r.begin(); i < r.end(); ++i) {
      const glm::uvec3 f = m.faces[i];
      const FaceFrame fr = face_frame(m, f);
      float rhs[3] = {0, 0, 0};
      float w[3][3] = {};
      for (int j = 0; j < 3; ++j) {
        const float u = glm::dot(fr.e[j], fr.t), v = glm::dot(fr.e[j], fr.b);
        w[0][0] += u * u;
        w[1][0] += u * v;
        w[2][2] += v * v;
        // Edge j runs from corner j+1 to corner j+2 (e[0] = p2 - p1, ...).
        const glm::vec3 dn = m.normals[f[(j + 2) % 3]] - m.normals[f[(j + 1) % 3]];
        const float dnu = glm::dot(dn, fr.t), dnv = glm::dot(dn, fr.b);
        rhs[0] += dnu * u;
        rhs[1] += dnu * v + dnv * u;
        rhs[2] += dnv * v;
      }
      w[1][1] = w[0][0] + w[2][2];
      w[2][1] = w[1][0];
      FaceTensor& out = ft[i];
      out.t = fr.t;
      out.b = fr.b;
      out.ok = ldlt_solve<3>(w, rhs) && std::isfinite(rhs[0]) && std::isfinite(rhs[1]) && std::isfinite(rhs[2]);
      out.k = glm::vec4(rhs[0], rhs[1], rhs[2], 0.0f);
    }
  });

  // Per vertex: the Voronoi-weighted mean of its faces' tensors in its own frame, diagonalized.
  tbb::parallel_for(tbb::blocked_range<size_t>(0, nv, kGrain), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t v = r.begin(); v < r.end(); ++v) {
      float ku = 0.0f, kuv = 0.0f, kv = 0.0f;
      const float pa = m.point_areas[v];
      if (pa > 0.0f) {
        for (uint32_t k = m.vf_begin[v]; k < m.vf_begin[v + 1]; ++k) {
          const FaceTensor& t = ft[m.vf_face[k]];
          if (!t.ok) continue;
          float a, b, cc;
          project_tensor(t.t, t.b, t.k[0], t.k[1], t.k[2], c.dir1[v], c.dir2[v], a, b, cc);
          const float wt = m.corner_areas[m.vf_face[k]][m.vf_corner[k]] / pa;
          ku += wt * a;
          kuv += wt * b;
          kv += wt * cc;
        }
      }
      diagonalize(c.dir1[v], c.dir2[v], ku, kuv, kv, m.normals[v], c.dir1[v], c.dir2[v], c.k1[v], c.k2[v]);
    }
  });

  // Per face: the derivative tensor C that best maps the edges to the differences of the
  // vertex curvature tensors along them (least squares, 4 unknowns, 9 equations).
  tbb::parallel_for(tbb::blocked_range<size_t>(0, nf, kGrain), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t i = r.begin(); i < r.end(); ++i) {
      const glm::uvec3 f = m.faces[i];
      const FaceFrame fr = face_frame(m, f);
      glm::vec3 fcurv[3];
      for (int j = 0; j < 3; ++j) {
        const unsigned vj = f[j];
        project_tensor(c.dir1[vj], c.dir2[vj], c.k1[vj], 0.0f, c.k2[vj], fr.t, fr.b, fcurv[j][0], fcurv[j][1],
                       fcurv[j][2]);
      }
      float rhs[4] = {0, 0, 0, 0};
      float w[4][4] = {};
      for (int j = 0; j < 3; ++j) {
        const glm::vec3 dk = fcurv[(j + 2) % 3] - fcurv[(j + 1) % 3];
        const float u = glm::dot(fr.e[j], fr.t), v = glm::dot(fr.e[j], fr.b);
        w[0][0] += u * u;
        w[1][0] += u * v;
        w[3][3] += v * v;
        rhs[0] += u * dk[0];
        rhs[1] += v * dk[0] + 2.0f * u * dk[1];
        rhs[2] += 2.0f * v * dk[1] + u * dk[2];
        rhs[3] += v * dk[2];
      }
      w[1][1] = 2.0f * w[0][0] + w[3][3];
      w[2][1] = 2.0f * w[1][0];
      w[2][2] = w[0][0] + 2.0f * w[3][3];
      w[3][2] = w[1][0];
      FaceTensor& out = ft[i];
      out.t = fr.t;
      out.b = fr.b;
      out.ok = ldlt_solve<4>(w, rhs) && std::isfinite(rhs[0] + rhs[1] + rhs[2] + rhs[3]);
      out.k = glm::vec4(rhs[0], rhs[1], rhs[2], rhs[3]);
    }
  });

  tbb::parallel_for(tbb::blocked_range<size_t>(0, nv, kGrain), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t v = r.begin(); v < r.end(); ++v) {
      glm::vec4 d(0.0f);
      const float pa = m.point_areas[v];
      if (pa > 0.0f)
        for (uint32_t k = m.vf_begin[v]; k < m.vf_begin[v + 1]; ++k) {
          const FaceTensor& t = ft[m.vf_face[k]];
          if (!t.ok) continue;
          const float wt = m.corner_areas[m.vf_face[k]][m.vf_corner[k]] / pa;
          d += wt * project_dtensor(t.t, t.b, t.k, c.dir1[v], c.dir2[v]);
        }
      c.dcurv[v] = d;
    }
  });

  c.feature_size = feature_size(m, c);
  return c;
}

}  // namespace hardline

// Private quaternion and vector helpers for the feature pipeline. Quaternions are (w, x, y, z),
// Hamilton product, as HumanML3D's common/quaternion.py. Plain structs so that the hot loops
// stay allocation free and the operation order is explicit.
#pragma once

#include <cmath>

namespace motion {
namespace detail {

struct V3 {
  double x = 0, y = 0, z = 0;
};
struct Quat {
  double w = 1, x = 0, y = 0, z = 0;
};

inline V3 operator+(V3 a, V3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline V3 operator-(V3 a, V3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline V3 operator*(double s, V3 a) { return {s * a.x, s * a.y, s * a.z}; }
inline double dot(V3 a, V3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline V3 cross(V3 a, V3 b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline double norm(V3 a) { return std::sqrt(dot(a, a)); }

inline V3 load3(const double* p) { return {p[0], p[1], p[2]}; }
inline void store3(double* p, V3 v) {
  p[0] = v.x;
  p[1] = v.y;
  p[2] = v.z;
}

// q ⊗ r: applying the product applies r first, then q.
inline Quat qmul(Quat q, Quat r) {
  return {q.w * r.w - q.x * r.x - q.y * r.y - q.z * r.z,
          q.w * r.x + q.x * r.w + q.y * r.z - q.z * r.y,
          q.w * r.y - q.x * r.z + q.y * r.w + q.z * r.x,
          q.w * r.z + q.x * r.y - q.y * r.x + q.z * r.w};
}
inline Quat qinv(Quat q) { return {q.w, -q.x, -q.y, -q.z}; }

// v + 2w(u × v) + 2u × (u × v), the reference's qrot.
inline V3 qrot(Quat q, V3 v) {
  const V3 u{q.x, q.y, q.z};
  const V3 uv = cross(u, v);
  const V3 uuv = cross(u, uv);
  return {v.x + 2 * (q.w * uv.x + uuv.x), v.y + 2 * (q.w * uv.y + uuv.y),
          v.z + 2 * (q.w * uv.z + uuv.z)};
}

// Shortest-arc rotation taking direction a to direction b: normalise (|a||b| + a·b, a × b).
// The reference gives NaN when a and b are exactly opposite; here that case is a half turn
// about a fixed axis perpendicular to a (about -Y for a = -Z), so that synthetic poses with a
// limb exactly against its rest direction stay finite. `ok` is cleared for a zero vector.
inline Quat qbetween(V3 a, V3 b, bool* ok = nullptr) {
  const V3 c = cross(a, b);
  const double w = std::sqrt(dot(a, a) * dot(b, b)) + dot(a, b);
  const double n = std::sqrt(w * w + dot(c, c));
  if (n > 0 && std::isfinite(n)) return {w / n, c.x / n, c.y / n, c.z / n};
  const double na = norm(a);
  if (!(na > 0) || !(norm(b) > 0) || !std::isfinite(na)) {
    if (ok) *ok = false;
    return {};
  }
  const V3 u = (1.0 / na) * a;
  V3 axis = std::abs(u.x) < 0.9 ? cross(u, V3{1, 0, 0}) : cross(u, V3{0, 1, 0});
  axis = (1.0 / norm(axis)) * axis;
  return {0.0, axis.x, axis.y, axis.z};
}

// Columns 0 and 1 of the rotation matrix of q (scaled by 2/|q|², as quaternion_to_matrix):
// (R00, R10, R20, R01, R11, R21).
inline void quat_to_cont6d(Quat q, double* out) {
  const double s = 2.0 / (q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z);
  out[0] = 1 - s * (q.y * q.y + q.z * q.z);
  out[1] = s * (q.x * q.y + q.z * q.w);
  out[2] = s * (q.x * q.z - q.y * q.w);
  out[3] = s * (q.x * q.y - q.z * q.w);
  out[4] = 1 - s * (q.x * q.x + q.z * q.z);
  out[5] = s * (q.y * q.z + q.x * q.w);
}

// A rotation about +Y by angle θ, x' = c x + s z, z' = -s x + c z, with c = cos θ, s = sin θ.
// Every root rotation of the pipeline is such a rotation, (cos θ/2, 0, sin θ/2, 0); applying
// it this way costs 4 multiplies instead of qrot's 18.
struct YRot {
  double c = 1, s = 0;
};
// From a unit quaternion (w, 0, y, 0): c = w² - y², s = 2 w y.
inline YRot yrot_of(Quat q) { return {q.w * q.w - q.y * q.y, 2 * q.w * q.y}; }
inline V3 apply(YRot r, V3 v) { return {r.c * v.x + r.s * v.z, v.y, r.c * v.z - r.s * v.x}; }

// 3x3 row-major rotation from the 6D encoding: x = unit(first 3), z = unit(x × last 3),
// y = z × x, columns [x y z] (cont6d_to_matrix).
struct Mat3 {
  double m[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
};
inline Mat3 cont6d_to_matrix(const double* c) {
  V3 x{c[0], c[1], c[2]};
  x = (1.0 / norm(x)) * x;
  V3 z = cross(x, V3{c[3], c[4], c[5]});
  z = (1.0 / norm(z)) * z;
  const V3 y = cross(z, x);
  return {{x.x, y.x, z.x, x.y, y.y, z.y, x.z, y.z, z.z}};
}
inline Mat3 matmul(const Mat3& a, const Mat3& b) {
  Mat3 r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      r.m[3 * i + j] =
          a.m[3 * i] * b.m[j] + a.m[3 * i + 1] * b.m[3 + j] + a.m[3 * i + 2] * b.m[6 + j];
  return r;
}
inline V3 matvec(const Mat3& a, V3 v) {
  return {a.m[0] * v.x + a.m[1] * v.y + a.m[2] * v.z, a.m[3] * v.x + a.m[4] * v.y + a.m[5] * v.z,
          a.m[6] * v.x + a.m[7] * v.y + a.m[8] * v.z};
}

}  // namespace detail
}  // namespace motion

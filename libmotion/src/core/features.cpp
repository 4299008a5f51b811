#include "motion/core/features.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>

#include "internal.h"
#include "motion/core/error.h"
#include "motion/core/record.h"

namespace motion {

using detail::cross;
using detail::load3;
using detail::norm;
using detail::qbetween;
using detail::qinv;
using detail::qmul;
using detail::qrot;
using detail::Quat;
using detail::store3;
using detail::V3;

namespace detail {

void gaussian_filter_nearest(const double* in, double* out, int n, int stride, double sigma) {
  struct Kernel {
    double sigma = -1;
    int radius = 0;
    std::vector<double> w;  // w[0..radius], symmetric
  };
  thread_local Kernel k;
  thread_local std::vector<double> pad;
  if (k.sigma != sigma) {
    k.sigma = sigma;
    k.radius = static_cast<int>(4.0 * sigma + 0.5);
    k.w.assign(k.radius + 1, 0.0);
    double sum = 0;
    for (int i = -k.radius; i <= k.radius; ++i) sum += std::exp(-0.5 / (sigma * sigma) * i * i);
    for (int i = 0; i <= k.radius; ++i) k.w[i] = std::exp(-0.5 / (sigma * sigma) * i * i) / sum;
  }
  const int r = k.radius;
  pad.resize(static_cast<size_t>(n) + 2 * r);
  for (int i = 0; i < r; ++i) pad[i] = in[0];
  for (int i = 0; i < n; ++i) pad[r + i] = in[static_cast<int64_t>(i) * stride];
  for (int i = 0; i < r; ++i) pad[r + n + i] = in[static_cast<int64_t>(n - 1) * stride];
  const double* w = k.w.data();
  // Each output sums c0 w0 + (c1 + c-1) w1 + ... in that order, as SciPy's correlate1d does for
  // symmetric weights; looping over the outputs innermost keeps that order and vectorises.
  thread_local std::vector<double> acc;
  acc.resize(n);
  const double* c = pad.data() + r;
  for (int i = 0; i < n; ++i) acc[i] = c[i] * w[0];
  for (int j = 1; j <= r; ++j) {
    const double wj = w[j];
    const double* hi = c + j;
    const double* lo = c - j;
    double* a = acc.data();
    for (int i = 0; i < n; ++i) a[i] += (hi[i] + lo[i]) * wj;
  }
  for (int i = 0; i < n; ++i) out[static_cast<int64_t>(i) * stride] = acc[i];
}

void ik_root_rotations(const Skeleton& skel, const double* P, int T, bool smooth, Quat* r,
                       std::vector<double>& scratch, const char* what) {
  const int J = skel.n_joints;
  scratch.resize(static_cast<size_t>(6) * T);
  double* f = scratch.data();
  double* fs = f + 3 * T;
  // The reference's IK unpacks the face joints as (l_hip, r_hip, sdr_r, sdr_l), so the hip term
  // is reversed relative to the initial facing of process_file (spec 4.6, pitfall 2).
  const int l_hip = skel.face_joints[0], r_hip = skel.face_joints[1];
  const int sdr_r = skel.face_joints[2], sdr_l = skel.face_joints[3];
  for (int t = 0; t < T; ++t) {
    const double* p = P + static_cast<int64_t>(t) * J * 3;
    V3 across = (load3(p + 3 * r_hip) - load3(p + 3 * l_hip)) +
                (load3(p + 3 * sdr_r) - load3(p + 3 * sdr_l));
    const double n = norm(across);
    if (!(n > 0) || !std::isfinite(n))
      throw Error(fmt::format("{}: frame {}: the facing joints give no across direction", what, t));
    across = (1.0 / n) * across;
    store3(f + 3 * t, cross(V3{0, 1, 0}, across));
  }
  const double* src = f;
  if (smooth) {
    // f = (0, 1, 0) x across has y == 0 exactly, so only x and z need the filter.
    gaussian_filter_nearest(f, fs, T, 3, 20.0);
    gaussian_filter_nearest(f + 2, fs + 2, T, 3, 20.0);
    for (int t = 0; t < T; ++t) fs[3 * t + 1] = f[3 * t + 1];
    src = fs;
  }
  for (int t = 0; t < T; ++t) {
    V3 fw = load3(src + 3 * t);
    const double n = norm(fw);
    if (!(n > 0))
      throw Error(fmt::format("{}: frame {}: the facing direction is vertical or vanishes", what, t));
    fw = (1.0 / n) * fw;
    r[t] = qbetween(fw, V3{0, 0, 1});
  }
  r[0] = Quat{1, 0, 0, 0};
}

}  // namespace detail

namespace {

struct Workspace {
  std::vector<double> g;  // [T, J, 3] positions being canonicalised, then global positions G
  std::vector<Quat> r;    // [T] root rotations
  std::vector<double> scratch;
  std::vector<V3> raw;    // [J] raw offsets
  std::vector<int> axis;  // [J] 0/1/2 when raw offset j is ±x/±y/±z, else -1
};

Workspace& workspace() {
  thread_local Workspace w;
  return w;
}

// True when every value is finite: the exponent bits are not all ones. Branch free so that it
// vectorises; the slow search for the first bad value runs only on failure.
inline bool all_finite(const float* p, int64_t n) {
  uint32_t bad = 0;
  for (int64_t i = 0; i < n; ++i) {
    uint32_t b;
    std::memcpy(&b, p + i, 4);
    bad |= static_cast<uint32_t>((b & 0x7f800000u) == 0x7f800000u);
  }
  return bad == 0;
}
inline bool all_finite(const double* p, int64_t n) {
  uint64_t bad = 0;
  for (int64_t i = 0; i < n; ++i) {
    uint64_t b;
    std::memcpy(&b, p + i, 8);
    bad |= static_cast<uint64_t>((b & 0x7ff0000000000000ull) == 0x7ff0000000000000ull);
  }
  return bad == 0;
}

template <typename In>
void check_joints_impl(const Array<In>& a, const Skeleton& skel, const std::string& what,
                       int64_t min_frames) {
  if (a.ndim() != 3 || a.dim(1) != skel.n_joints || a.dim(2) != 3 || a.dim(0) < min_frames)
    throw Error(fmt::format("{}: expected joints [T, {}, 3] with T >= {} ({} skeleton), got {}",
                            what, skel.n_joints, min_frames, skel.name, shape_str(a.shape)));
  if (all_finite(a.ptr(), a.numel())) return;
  for (int64_t i = 0; i < a.numel(); ++i)
    if (!std::isfinite(static_cast<double>(a.data[i]))) {
      const int64_t per = skel.n_joints * 3;
      throw Error(fmt::format("{}: joints contain a non-finite value {} at frame {}, joint {}",
                              what, static_cast<double>(a.data[i]), i / per, (i % per) / 3));
    }
}

template <typename In>
void check_features_impl(const Array<In>& a, const Skeleton& skel, const std::string& what) {
  const int D = skel.feature_dim();
  if (a.ndim() != 2 || a.dim(1) != D || a.dim(0) < 1)
    throw Error(fmt::format("{}: expected features [N, {}] with N >= 1 ({} skeleton), got {}",
                            what, D, skel.name, shape_str(a.shape)));
  if (all_finite(a.ptr(), a.numel())) return;
  for (int64_t i = 0; i < a.numel(); ++i)
    if (!std::isfinite(static_cast<double>(a.data[i])))
      throw Error(fmt::format("{}: features contain a non-finite value {} at row {}, dim {}", what,
                              static_cast<double>(a.data[i]), i / D, i % D));
}

// process_file (spec 4.1 - 4.11). P: [T, J, 3]; out: [T-1, D].
template <typename In, typename Out>
void extract_core(const Skeleton& skel, const In* P, int T, const FeatureOptions& opt, Out* out) {
  const int J = skel.n_joints;
  const int D = skel.feature_dim();
  const int64_t JS = static_cast<int64_t>(J) * 3;
  Workspace& ws = workspace();
  ws.g.resize(static_cast<size_t>(T) * JS);
  ws.r.resize(T);
  double* G = ws.g.data();
  const auto at = [&](const In* base, int t, int j) {
    const In* p = base + t * JS + 3 * j;
    return V3{static_cast<double>(p[0]), static_cast<double>(p[1]), static_cast<double>(p[2])};
  };

  // 4.1 Uniform skeleton: keep bone directions, take the target lengths, scale only the root
  // trajectory by the ratio of the (right) leg lengths.
  if (opt.uniform_skeleton) {
    const auto src_len = [&](int j) { return norm(at(P, 0, j) - at(P, 0, skel.parents[j])); };
    const double src_leg = src_len(skel.leg_idx1) + src_len(skel.leg_idx2);
    const double tgt_leg = skel.bone_lengths[skel.leg_idx1] + skel.bone_lengths[skel.leg_idx2];
    const double scale = tgt_leg / src_leg;
    if (!(src_leg > 0) || !std::isfinite(scale))
      throw Error(fmt::format("extract_features: frame 0: leg bones {} and {} have zero length",
                              skel.leg_idx1, skel.leg_idx2));
    for (int t = 0; t < T; ++t) {
      double* g = G + t * JS;
      store3(g, scale * at(P, t, 0));
      for (const auto& chain : skel.chains) {
        for (size_t i = 1; i < chain.size(); ++i) {
          const int a = chain[i - 1], b = chain[i];
          const V3 d = at(P, t, b) - at(P, t, a);
          const double n = norm(d);
          if (!(n > 0))
            throw Error(fmt::format(
                "extract_features: frame {}: bone {} -> {} has zero length", t, a, b));
          store3(g + 3 * b, load3(g + 3 * a) + (skel.bone_lengths[b] / n) * d);
        }
      }
    }
  } else {
    for (int64_t i = 0; i < T * JS; ++i) G[i] = static_cast<double>(P[i]);
  }

  // 4.2 floor (global minimum), 4.3 frame-0 root xz at the origin, 4.4 face +Z at frame 0 with
  // the hips + shoulders "across" of process_file. The facing rotation is about +Y (the forward
  // vector is horizontal), so all three steps are one pass: G = Ry(q0) (G - (ox, floor, oz)).
  double floor_y = std::numeric_limits<double>::infinity();
  for (int64_t i = 1; i < T * JS; i += 3) floor_y = std::min(floor_y, G[i]);
  detail::YRot q0;
  {
    const auto& fj = skel.face_joints;  // r_hip, l_hip, sdr_r, sdr_l
    V3 across = (load3(G + 3 * fj[0]) - load3(G + 3 * fj[1])) +
                (load3(G + 3 * fj[2]) - load3(G + 3 * fj[3]));
    const double na = norm(across);
    if (!(na > 0))
      throw Error("extract_features: frame 0: the facing joints give no across direction");
    across = (1.0 / na) * across;
    V3 fwd = cross(V3{0, 1, 0}, across);
    const double nf = norm(fwd);
    if (!(nf > 0)) throw Error("extract_features: frame 0: the facing direction is vertical");
    fwd = (1.0 / nf) * fwd;
    q0 = detail::yrot_of(qbetween(fwd, V3{0, 0, 1}));
  }
  {
    const V3 origin{G[0], floor_y, G[2]};
    for (int64_t i = 0; i < T * JS; i += 3) store3(G + i, detail::apply(q0, load3(G + i) - origin));
  }

  // 4.6 Root rotations from the smoothed IK facing, r[0] = identity.
  Quat* r = ws.r.data();
  detail::ik_root_rotations(skel, G, T, true, r, ws.scratch, "extract_features");

  // Raw offsets are unit axis vectors (±x, ±y, ±z) in both skeletons: dot and cross with them
  // are a pick and a sign. axis = -1 falls back to the general products.
  ws.raw.resize(J);
  ws.axis.resize(J);
  for (int j = 0; j < J; ++j) {
    const Eigen::Vector3d& o = skel.raw_offsets[j];
    ws.raw[j] = V3{o.x(), o.y(), o.z()};
    ws.axis[j] = -1;
    for (int k = 0; k < 3; ++k)
      if (std::abs(o[k]) == 1.0 && o[(k + 1) % 3] == 0.0 && o[(k + 2) % 3] == 0.0) ws.axis[j] = k;
  }
  const V3* raw = ws.raw.data();
  const int* axis = ws.axis.data();
  const double thr = opt.feet_threshold >= 0 ? opt.feet_threshold : skel.feet_threshold;
  const int ric0 = 4, rot0 = 4 + 3 * (J - 1), vel0 = 4 + 9 * (J - 1), foot0 = D - 4;
  const int feet[4] = {skel.foot_left[0], skel.foot_left[1], skel.foot_right[0],
                       skel.foot_right[1]};
  // With the uniform skeleton every bone of G has its target length (to rounding), so the
  // bone norms below need no square root.
  const bool known_lengths = opt.uniform_skeleton;
  const auto put3 = [](Out* p, V3 v) {
    p[0] = static_cast<Out>(v.x);
    p[1] = static_cast<Out>(v.y);
    p[2] = static_cast<Out>(v.z);
  };
  for (int t = 0; t + 1 < T; ++t) {
    Out* row = out + static_cast<int64_t>(t) * D;
    const double* g = G + t * JS;
    const double* gn = g + JS;
    const Quat rt = r[t], rn = r[t + 1];
    const detail::YRot yt = detail::yrot_of(rt);
    // 4.8 root velocities: linear in the heading frame of t+1, angular as asin of dq.y.
    const Quat dq = qmul(rn, qinv(rt));
    row[0] = static_cast<Out>(std::asin(std::clamp(dq.y, -1.0, 1.0)));
    const V3 v = detail::apply(detail::yrot_of(rn), load3(gn) - load3(g));
    row[1] = static_cast<Out>(v.x);
    row[2] = static_cast<Out>(v.z);
    row[3] = static_cast<Out>(g[1]);
    // 4.9 ric: subtract this frame's root x and z (not y), rotate into the heading frame.
    const V3 root_xz{g[0], 0.0, g[2]};
    for (int j = 1; j < J; ++j)
      put3(row + ric0 + 3 * (j - 1), detail::apply(yt, load3(g + 3 * j) - root_xz));
    // 4.7 local rotations of the bone ending at each joint, relative to the chain's parent
    // rotation, which starts at r[t] in every chain (the arm chains too). qbetween is left
    // unnormalised, (|v| + a.v, a x v): the 6D formula scales by 2/|q|^2, so the scale cancels.
    for (const auto& chain : skel.chains) {
      Quat R = rt;
      for (size_t i = 1; i < chain.size(); ++i) {
        const int a = chain[i - 1], b = chain[i];
        const V3 d = load3(g + 3 * b) - load3(g + 3 * a);
        const double len = known_lengths ? skel.bone_lengths[b] : norm(d);
        Quat gb;
        switch (axis[b]) {
          case 0: {
            const double sg = raw[b].x;
            gb = {len + sg * d.x, 0.0, -sg * d.z, sg * d.y};
            break;
          }
          case 1: {
            const double sg = raw[b].y;
            gb = {len + sg * d.y, sg * d.z, 0.0, -sg * d.x};
            break;
          }
          case 2: {
            const double sg = raw[b].z;
            gb = {len + sg * d.z, -sg * d.y, sg * d.x, 0.0};
            break;
          }
          default: {
            const V3 c = cross(raw[b], d);
            gb = {len + detail::dot(raw[b], d), c.x, c.y, c.z};
          }
        }
        // Within ~1e-4 rad of exactly against the rest direction the cheap form loses precision.
        if (!(gb.w > 1e-9 * len)) gb = qbetween(raw[b], d);
        double c6[6];
        detail::quat_to_cont6d(qmul(qinv(R), gb), c6);
        Out* o6 = row + rot0 + 6 * (b - 1);
        for (int k = 0; k < 6; ++k) o6[k] = static_cast<Out>(c6[k]);
        R = gb;
      }
    }
    // 4.10 local velocities with this frame's rotation.
    for (int j = 0; j < J; ++j)
      put3(row + vel0 + 3 * j, detail::apply(yt, load3(gn + 3 * j) - load3(g + 3 * j)));
    // 4.5 foot contacts: squared displacement strictly below the threshold.
    for (int k = 0; k < 4; ++k) {
      const double* pa = g + 3 * feet[k];
      const double* pb = gn + 3 * feet[k];
      const double dx = pb[0] - pa[0], dy = pb[1] - pa[1], dz = pb[2] - pa[2];
      row[foot0 + k] = (dx * dx + dy * dy + dz * dz) < thr ? Out(1) : Out(0);
    }
  }
}

template <typename T>
Array<T> extract_impl(const Array<T>& joints, const FeatureOptions& opt) {
  opt.validate();
  const Skeleton& skel = *opt.skeleton;
  check_joints_impl(joints, skel, "extract_features", 2);
  const int T_ = static_cast<int>(joints.dim(0));
  Array<T> out({T_ - 1, skel.feature_dim()});
  extract_core(skel, joints.ptr(), T_, opt, out.ptr());
  return out;
}

// recover_root_rot_pos + recover_from_ric (spec 5).
template <typename T>
Array<T> recover_impl(const Array<T>& f, const Skeleton& skel) {
  check_features_impl(f, skel, "recover_joints");
  const int J = skel.n_joints;
  const int D = skel.feature_dim();
  const int64_t N = f.dim(0);
  Array<T> out({N, J, 3});
  double a = 0, px = 0, pz = 0;
  for (int64_t t = 0; t < N; ++t) {
    const T* row = f.ptr() + t * D;
    if (t > 0) a += static_cast<double>(row[-D]);
    const detail::YRot rq_inv = detail::yrot_of(Quat{std::cos(a), 0.0, -std::sin(a), 0.0});
    if (t > 0) {
      const V3 v = detail::apply(rq_inv, V3{static_cast<double>(row[1 - D]), 0.0,
                                            static_cast<double>(row[2 - D])});
      px += v.x;
      pz += v.z;
    }
    T* o = out.ptr() + t * J * 3;
    o[0] = static_cast<T>(px);
    o[1] = row[3];
    o[2] = static_cast<T>(pz);
    for (int j = 1; j < J; ++j) {
      const T* ric = row + 4 + 3 * (j - 1);
      const double x = static_cast<double>(ric[0]), z = static_cast<double>(ric[2]);
      o[3 * j] = static_cast<T>(rq_inv.c * x + rq_inv.s * z + px);
      o[3 * j + 1] = ric[1];
      o[3 * j + 2] = static_cast<T>(rq_inv.c * z - rq_inv.s * x + pz);
    }
  }
  return out;
}

template <typename T>
Array<T> recover_rot_impl(const Array<T>& f, const Skeleton& skel) {
  check_features_impl(f, skel, "recover_joints_from_rot");
  const int J = skel.n_joints;
  const int D = skel.feature_dim();
  const int64_t N = f.dim(0);
  DoubleArray df({N, D});
  for (int64_t i = 0; i < df.numel(); ++i) df.data[i] = static_cast<double>(f.data[i]);
  DoubleArray rot, pos;
  recover_root(df, &rot, &pos);
  DoubleArray c6({N, J, 6});
  const int rot0 = 4 + 3 * (J - 1);
  for (int64_t t = 0; t < N; ++t) {
    double* c = c6.ptr() + t * J * 6;
    const double* q = rot.ptr() + 4 * t;
    detail::quat_to_cont6d(Quat{q[0], q[1], q[2], q[3]}, c);
    for (int i = 0; i < 6 * (J - 1); ++i) c[6 + i] = df.data[t * D + rot0 + i];
  }
  const DoubleArray j = forward_kinematics_cont6d(skel, c6, pos);
  Array<T> out(j.shape);
  for (int64_t i = 0; i < j.numel(); ++i) out.data[i] = static_cast<T>(j.data[i]);
  return out;
}

}  // namespace

void FeatureOptions::validate() const {
  if (!skeleton) throw Error("FeatureOptions: skeleton must not be null");
  if (!std::isfinite(feet_threshold))
    throw Error(fmt::format("FeatureOptions: feet_threshold must be finite, got {}",
                            feet_threshold));
}

FloatArray extract_features(const FloatArray& joints, const FeatureOptions& opt) {
  return extract_impl(joints, opt);
}
DoubleArray extract_features(const DoubleArray& joints, const FeatureOptions& opt) {
  return extract_impl(joints, opt);
}

FloatArray recover_joints(const FloatArray& features, const Skeleton& skel) {
  return recover_impl(features, skel);
}
DoubleArray recover_joints(const DoubleArray& features, const Skeleton& skel) {
  return recover_impl(features, skel);
}

FloatArray recover_joints_from_rot(const FloatArray& features, const Skeleton& skel) {
  return recover_rot_impl(features, skel);
}
DoubleArray recover_joints_from_rot(const DoubleArray& features, const Skeleton& skel) {
  return recover_rot_impl(features, skel);
}

void recover_root(const DoubleArray& f, DoubleArray* root_rot, DoubleArray* root_pos) {
  const Skeleton& skel = Skeleton::by_feature_dim(f.ndim() == 2 ? static_cast<int>(f.dim(1)) : 0);
  check_features_impl(f, skel, "recover_root");
  const int D = skel.feature_dim();
  const int64_t N = f.dim(0);
  DoubleArray rot({N, 4}), pos({N, 3});
  double a = 0, px = 0, pz = 0;
  for (int64_t t = 0; t < N; ++t) {
    const double* row = f.ptr() + t * D;
    if (t > 0) {
      a += row[-D];
      const V3 v = qrot(Quat{std::cos(a), 0.0, -std::sin(a), 0.0}, V3{row[1 - D], 0.0, row[2 - D]});
      px += v.x;
      pz += v.z;
    }
    double* q = rot.ptr() + 4 * t;
    q[0] = std::cos(a), q[1] = 0, q[2] = std::sin(a), q[3] = 0;
    double* p = pos.ptr() + 3 * t;
    p[0] = px, p[1] = row[3], p[2] = pz;
  }
  if (root_rot) *root_rot = std::move(rot);
  if (root_pos) *root_pos = std::move(pos);
}

void check_features(const FloatArray& a, const Skeleton& skel, const std::string& what) {
  check_features_impl(a, skel, what);
}
void check_joints(const FloatArray& a, const Skeleton& skel, const std::string& what) {
  check_joints_impl(a, skel, what, 1);
}

namespace {

// The skeleton that `pick` chooses; its error gets `what` in front.
template <typename Pick>
const Skeleton& skeleton_in_context(const std::string& what, Pick pick) {
  try {
    return pick();
  } catch (const std::exception& e) {
    rethrow_with_context(what, e);
  }
}

}  // namespace

bool record_joints(const Record& r, DoubleArray& out, const std::string& what_in) {
  const std::string what = what_in.empty() ? fmt::format("record '{}'", r.name) : what_in;
  const bool features = r.kind == RecordKind::kFeatures && !r.meta.value("normalized", false);
  if (!features && r.kind != RecordKind::kJoints) return false;
  FloatArray joints = r.floats();
  if (features) {
    if (joints.ndim() != 2)
      throw Error(fmt::format("{}: expected features [N, D], got {}", what, shape_str(joints.shape)));
    const Skeleton& skel = skeleton_in_context(
        what, [&]() -> const Skeleton& { return Skeleton::by_feature_dim(static_cast<int>(joints.dim(1))); });
    check_features(joints, skel, what);
    joints = recover_joints(joints, skel);
  } else {
    if (joints.ndim() != 3 || joints.dim(2) != 3)
      throw Error(fmt::format("{}: expected joints [T, J, 3], got {}", what, shape_str(joints.shape)));
    check_joints(joints,
                 skeleton_in_context(what, [&]() -> const Skeleton& {
                   return Skeleton::by_joint_count(static_cast<int>(joints.dim(1)));
                 }),
                 what);
  }
  out = DoubleArray(joints.shape);
  for (size_t i = 0; i < out.data.size(); ++i) out.data[i] = joints.data[i];
  return true;
}

DoubleArray require_record_joints(const Record& r, const std::string& what_in) {
  DoubleArray out;
  if (record_joints(r, out, what_in)) return out;
  const std::string what = what_in.empty() ? fmt::format("record '{}'", r.name) : what_in;
  const bool normalized = r.kind == RecordKind::kFeatures;
  throw Error(fmt::format("{}: expected joints or unnormalized features, got {}{}", what,
                          record_kind_name(r.kind),
                          normalized ? " that are normalized (motion-norm --inverse first)" : ""));
}

}  // namespace motion

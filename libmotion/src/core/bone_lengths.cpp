#include "motion/core/bone_lengths.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "motion/core/error.h"

namespace motion {
namespace {

void check(const Skeleton& skel, const DoubleArray& a, const char* what) {
  if (a.ndim() != 3 || a.dim(1) != skel.n_joints || a.dim(2) != 3 || a.dim(0) < 1)
    throw Error(fmt::format("{}: expected joints [T, {}, 3] with T >= 1 ({} skeleton), got {}", what,
                            skel.n_joints, skel.name, shape_str(a.shape)));
  for (int64_t i = 0; i < a.numel(); ++i)
    if (!std::isfinite(a.data[static_cast<size_t>(i)])) {
      const int64_t per = skel.n_joints * 3;
      throw Error(fmt::format("{}: joints contain a non-finite value {} at frame {}, joint {}", what,
                              a.data[static_cast<size_t>(i)], i / per, (i % per) / 3));
    }
}

double median(std::vector<double> v) {
  const size_t n = v.size(), h = n / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(h), v.end());
  const double hi = v[h];
  if (n % 2) return hi;
  return 0.5 * (hi + *std::max_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(h)));
}

}  // namespace

BoneLengthMode parse_bone_length_mode(const std::string& name) {
  if (name == "off") return BoneLengthMode::kOff;
  if (name == "clip") return BoneLengthMode::kClip;
  if (name == "skeleton") return BoneLengthMode::kSkeleton;
  throw Error(fmt::format("bone lengths: unknown mode '{}' (expected clip, skeleton or off)", name));
}

const char* bone_length_mode_name(BoneLengthMode mode) {
  switch (mode) {
    case BoneLengthMode::kOff: return "off";
    case BoneLengthMode::kClip: return "clip";
    case BoneLengthMode::kSkeleton: return "skeleton";
  }
  return "?";
}

DoubleArray bone_lengths_per_frame(const Skeleton& skel, const DoubleArray& joints) {
  check(skel, joints, "bone lengths");
  const int nj = skel.n_joints;
  const int64_t nt = joints.dim(0);
  DoubleArray out({nt, nj});
  for (int64_t t = 0; t < nt; ++t) {
    const double* p = joints.ptr() + t * nj * 3;
    for (int j = 1; j < nj; ++j) {
      const double* a = p + 3 * j;
      const double* b = p + 3 * skel.parents[j];
      out.data[static_cast<size_t>(t * nj + j)] =
          std::sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) + (a[2] - b[2]) * (a[2] - b[2]));
    }
  }
  return out;
}

std::vector<double> median_bone_lengths(const Skeleton& skel, const DoubleArray& joints) {
  const DoubleArray len = bone_lengths_per_frame(skel, joints);
  const int nj = skel.n_joints;
  const int64_t nt = len.dim(0);
  std::vector<double> out(static_cast<size_t>(nj), 0.0), col(static_cast<size_t>(nt));
  for (int j = 1; j < nj; ++j) {
    for (int64_t t = 0; t < nt; ++t) col[static_cast<size_t>(t)] = len.data[static_cast<size_t>(t * nj + j)];
    out[static_cast<size_t>(j)] = median(col);
  }
  return out;
}

std::vector<double> target_bone_lengths(const Skeleton& skel, const DoubleArray& joints, BoneLengthMode mode) {
  if (mode == BoneLengthMode::kOff) throw Error("bone lengths: mode 'off' has no target lengths");
  std::vector<double> med = median_bone_lengths(skel, joints);
  if (mode == BoneLengthMode::kClip) return med;
  double sum_clip = 0, sum_skel = 0;
  for (int j = 1; j < skel.n_joints; ++j) {
    sum_clip += med[static_cast<size_t>(j)];
    sum_skel += skel.bone_lengths[static_cast<size_t>(j)];
  }
  if (!(sum_clip > 0) || !(sum_skel > 0))
    throw Error(fmt::format("bone lengths: cannot scale the {} skeleton to a clip whose bones sum to {} m",
                            skel.name, sum_clip));
  const double s = sum_clip / sum_skel;
  std::vector<double> out(static_cast<size_t>(skel.n_joints), 0.0);
  for (int j = 1; j < skel.n_joints; ++j) out[static_cast<size_t>(j)] = skel.bone_lengths[static_cast<size_t>(j)] * s;
  return out;
}

DoubleArray project_bone_lengths(const Skeleton& skel, const DoubleArray& joints, const std::vector<double>& lengths) {
  check(skel, joints, "bone-length projection");
  const int nj = skel.n_joints;
  if (static_cast<int>(lengths.size()) != nj)
    throw Error(fmt::format("bone-length projection: expected {} target lengths ({} skeleton), got {}", nj,
                            skel.name, lengths.size()));
  for (int j = 1; j < nj; ++j)
    if (!std::isfinite(lengths[static_cast<size_t>(j)]) || !(lengths[static_cast<size_t>(j)] > 0))
      throw Error(fmt::format("bone-length projection: target length of bone {} ('{}') must be finite and > 0, got {}",
                              j, skel.joint_names[static_cast<size_t>(j)], lengths[static_cast<size_t>(j)]));
  const int64_t nt = joints.dim(0);
  DoubleArray out(joints.shape);
  // Last known unit direction of each bone: the rest direction until a frame gives one.
  std::vector<Eigen::Vector3d> dir(skel.raw_offsets.begin(), skel.raw_offsets.end());
  for (int64_t t = 0; t < nt; ++t) {
    const double* p = joints.ptr() + t * nj * 3;
    double* q = out.ptr() + t * nj * 3;
    q[0] = p[0];
    q[1] = p[1];
    q[2] = p[2];
    for (const auto& chain : skel.chains)
      for (size_t i = 1; i < chain.size(); ++i) {
        const int a = chain[i - 1], b = chain[i];
        Eigen::Vector3d d(p[3 * b] - p[3 * a], p[3 * b + 1] - p[3 * a + 1], p[3 * b + 2] - p[3 * a + 2]);
        const double n = d.norm();
        if (n > 1e-12) dir[static_cast<size_t>(b)] = d / n;
        const Eigen::Vector3d c = Eigen::Vector3d(q[3 * a], q[3 * a + 1], q[3 * a + 2]) +
                                  lengths[static_cast<size_t>(b)] * dir[static_cast<size_t>(b)];
        q[3 * b] = c.x();
        q[3 * b + 1] = c.y();
        q[3 * b + 2] = c.z();
      }
  }
  return out;
}

DoubleArray project_bone_lengths(const Skeleton& skel, const DoubleArray& joints, BoneLengthMode mode) {
  check(skel, joints, "bone-length projection");
  if (mode == BoneLengthMode::kOff) return joints;
  return project_bone_lengths(skel, joints, target_bone_lengths(skel, joints, mode));
}

FloatArray project_bone_lengths(const Skeleton& skel, const FloatArray& joints, BoneLengthMode mode) {
  if (mode == BoneLengthMode::kOff) return joints;
  DoubleArray d(joints.shape);
  for (size_t i = 0; i < d.data.size(); ++i) d.data[i] = joints.data[i];
  const DoubleArray p = project_bone_lengths(skel, d, mode);
  FloatArray out(p.shape);
  for (size_t i = 0; i < out.data.size(); ++i) out.data[i] = static_cast<float>(p.data[i]);
  return out;
}

BoneLengthSpread bone_length_spread(const Skeleton& skel, const DoubleArray& joints) {
  const DoubleArray len = bone_lengths_per_frame(skel, joints);
  const int nj = skel.n_joints;
  const int64_t nt = len.dim(0);
  BoneLengthSpread s;
  s.mean.assign(static_cast<size_t>(nj), 0.0);
  s.std.assign(static_cast<size_t>(nj), 0.0);
  s.cv.assign(static_cast<size_t>(nj), 0.0);
  s.worst_cv = -1;
  for (int j = 1; j < nj; ++j) {
    double m = 0, v = 0;
    for (int64_t t = 0; t < nt; ++t) m += len.data[static_cast<size_t>(t * nj + j)];
    m /= static_cast<double>(nt);
    for (int64_t t = 0; t < nt; ++t) {
      const double e = len.data[static_cast<size_t>(t * nj + j)] - m;
      v += e * e;
    }
    const size_t u = static_cast<size_t>(j);
    s.mean[u] = m;
    s.std[u] = std::sqrt(v / static_cast<double>(nt));
    s.cv[u] = m > 0 ? s.std[u] / m : 0.0;
    s.mean_cv += s.cv[u];
    if (s.cv[u] > s.worst_cv) {
      s.worst_cv = s.cv[u];
      s.worst_bone = j;
    }
  }
  if (nj > 1) s.mean_cv /= static_cast<double>(nj - 1);
  if (s.worst_cv < 0) s.worst_cv = 0;
  return s;
}

}  // namespace motion

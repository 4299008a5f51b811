#include "motion/interchange/foot_cleanup.h"

#include <fmt/format.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>

#include "motion/core/error.h"

namespace motion {
namespace {

using Vec3 = Eigen::Vector3d;

void check(const Skeleton& skel, const DoubleArray& joints, const char* what) {
  if (joints.ndim() != 3 || joints.dim(1) != skel.n_joints || joints.dim(2) != 3 || joints.dim(0) < 1)
    throw Error(fmt::format("{}: expected joints [T, {}, 3], got {}", what, skel.n_joints, shape_str(joints.shape)));
}

Vec3 get(const DoubleArray& a, int64_t t, int j, int nj) {
  const double* p = a.ptr() + (t * nj + j) * 3;
  return Vec3(p[0], p[1], p[2]);
}
void put(DoubleArray& a, int64_t t, int j, int nj, const Vec3& v) {
  double* p = a.ptr() + (t * nj + j) * 3;
  p[0] = v.x();
  p[1] = v.y();
  p[2] = v.z();
}

}  // namespace

void FootCleanupOptions::validate() const {
  if (blend_frames < 0 || blend_frames > 100)
    throw Error(fmt::format("foot cleanup: blend frames must be in [0, 100], got {}", blend_frames));
  if (!(threshold > 0)) throw Error(fmt::format("foot cleanup: threshold must be > 0, got {}", threshold));
}

DoubleArray contacts_from_joints(const Skeleton& skel, const DoubleArray& joints, double threshold,
                                 double max_height) {
  check(skel, joints, "foot contacts");
  if (!(threshold > 0) || !std::isfinite(threshold))
    throw Error(fmt::format("foot contacts: threshold must be finite and > 0, got {}", threshold));
  if (!(max_height >= 0) || !std::isfinite(max_height))
    throw Error(fmt::format("foot contacts: max height must be finite and >= 0 (0 = no height test), got {}",
                            max_height));
  const int nj = skel.n_joints;
  const int64_t nt = joints.dim(0);
  const int feet[4] = {skel.foot_left[0], skel.foot_left[1], skel.foot_right[0], skel.foot_right[1]};
  double floor[4];
  for (int k = 0; k < 4; ++k) {
    floor[k] = get(joints, 0, feet[k], nj).y();
    for (int64_t t = 1; t < nt; ++t) floor[k] = std::min(floor[k], get(joints, t, feet[k], nj).y());
  }
  DoubleArray c({nt, 4});
  for (int64_t t = 0; t + 1 < nt; ++t)
    for (int k = 0; k < 4; ++k) {
      const bool still = (get(joints, t + 1, feet[k], nj) - get(joints, t, feet[k], nj)).squaredNorm() < threshold;
      const bool low = max_height <= 0 || get(joints, t, feet[k], nj).y() - floor[k] < max_height;
      c.data[static_cast<size_t>(t * 4 + k)] = still && low ? 1.0 : 0.0;
    }
  if (nt >= 2)
    for (int k = 0; k < 4; ++k) c.data[static_cast<size_t>((nt - 1) * 4 + k)] = c.data[static_cast<size_t>((nt - 2) * 4 + k)];
  return c;
}

DoubleArray contacts_from_features(const FloatArray& f) {
  if (f.ndim() != 2 || f.dim(1) < 8)
    throw Error(fmt::format("foot contacts: expected features [N, D], got {}", shape_str(f.shape)));
  const int64_t n = f.dim(0), d = f.dim(1);
  DoubleArray c({n, 4});
  for (int64_t t = 0; t < n; ++t)
    for (int k = 0; k < 4; ++k) c.data[static_cast<size_t>(t * 4 + k)] = f.data[static_cast<size_t>(t * d + d - 4 + k)] > 0.5f;
  return c;
}

DoubleArray fix_feet(const Skeleton& skel, const DoubleArray& joints, const DoubleArray& contacts,
                     const FootCleanupOptions& opt) {
  opt.validate();
  check(skel, joints, "fix feet");
  const int nj = skel.n_joints;
  const int64_t nt = joints.dim(0);
  if (contacts.ndim() != 2 || contacts.dim(0) != nt || contacts.dim(1) != 4)
    throw Error(fmt::format("fix feet: expected contacts [{}, 4], got {}", nt, shape_str(contacts.shape)));
  DoubleArray out = joints;
  const std::array<int, 2> feet[2] = {skel.foot_left, skel.foot_right};
  for (int side = 0; side < 2; ++side) {
    const int ankle = feet[side][0], toe = feet[side][1];
    const int knee = skel.parents[ankle], hip = skel.parents[knee];
    // Per foot joint (0 = ankle, 1 = toe): the horizontal correction that holds it at the mean
    // position of each contact run. A run's last contact flag describes the step to the next
    // frame, so that frame is held too.
    std::vector<Vec3> delta[2];
    std::vector<double> weight[2];
    for (int which = 0; which < 2; ++which) {
      const int j = which == 0 ? ankle : toe;
      auto& dl = delta[which];
      auto& wt = weight[which];
      dl.assign(static_cast<size_t>(nt), Vec3::Zero());
      wt.assign(static_cast<size_t>(nt), 0.0);
      auto flag = [&](int64_t t) { return contacts.data[static_cast<size_t>(t * 4 + side * 2 + which)] > 0.5; };
      for (int64_t b = 0; b < nt;) {
        if (!flag(b)) { ++b; continue; }
        int64_t c = b;
        while (c < nt && flag(c)) ++c;
        const int64_t last = std::min(c, nt - 1);
        Vec3 mean = Vec3::Zero();
        for (int64_t k = b; k <= last; ++k) mean += get(joints, k, j, nj);
        mean /= static_cast<double>(last - b + 1);
        for (int64_t k = b; k <= last; ++k) {
          Vec3 d = mean - get(joints, k, j, nj);
          d.y() = 0;
          dl[static_cast<size_t>(k)] = d;
          wt[static_cast<size_t>(k)] = 1.0;
        }
        b = c + 1;
      }
      // Blend in and out: frames next to a run take a fading share of its boundary correction.
      const std::vector<Vec3> held = dl;
      const std::vector<double> held_w = wt;
      const int nb = opt.blend_frames;
      for (int64_t k = 0; k < nt; ++k) {
        if (held_w[static_cast<size_t>(k)] > 0) continue;
        double best = 0;
        Vec3 d = Vec3::Zero();
        for (int s = 1; s <= nb; ++s) {
          const double f = 1.0 - static_cast<double>(s) / (nb + 1);
          for (int64_t n : {k - s, k + s})
            if (n >= 0 && n < nt && held_w[static_cast<size_t>(n)] > 0 && f > best) {
              best = f;
              d = held[static_cast<size_t>(n)];
            }
        }
        dl[static_cast<size_t>(k)] = d * best;
        wt[static_cast<size_t>(k)] = best;
      }
    }
    for (int64_t k = 0; k < nt; ++k) {
      const double wa = weight[0][static_cast<size_t>(k)], wf = weight[1][static_cast<size_t>(k)];
      if (wa <= 0 && wf <= 0) continue;
      const Vec3 h = get(joints, k, hip, nj), kn = get(joints, k, knee, nj);
      const Vec3 a = get(joints, k, ankle, nj), f = get(joints, k, toe, nj);
      const double l1 = (kn - h).norm(), l2 = (a - kn).norm(), l3 = (f - a).norm();
      // The ankle follows its own hold; without one it moves with the held toe.
      const Vec3 da = wa > 0 ? delta[0][static_cast<size_t>(k)] : delta[1][static_cast<size_t>(k)];
      const Vec3 df = wf > 0 ? delta[1][static_cast<size_t>(k)] : delta[0][static_cast<size_t>(k)];
      Vec3 target = a + da;
      Vec3 axis = target - h;
      double dist = axis.norm();
      if (dist < 1e-9) continue;
      axis /= dist;
      const double max_reach = (l1 + l2) * (1 - 1e-6), min_reach = std::abs(l1 - l2) + 1e-6;
      dist = std::clamp(dist, min_reach, max_reach);
      target = h + axis * dist;
      // Knee in the leg's current bending plane (pole = the original knee).
      Vec3 pole = (kn - h) - (kn - h).dot(axis) * axis;
      if (pole.norm() < 1e-9) pole = Vec3(0, 0, 1) - axis.z() * axis;
      pole.normalize();
      const double x = (l1 * l1 - l2 * l2 + dist * dist) / (2 * dist);
      const double y = std::sqrt(std::max(0.0, l1 * l1 - x * x));
      put(out, k, knee, nj, h + axis * x + pole * y);
      put(out, k, ankle, nj, target);
      // The toe goes to its own target at the foot's length from the new ankle.
      Vec3 toe_dir = (f + df) - target;
      if (toe_dir.norm() < 1e-9) toe_dir = f - a;
      put(out, k, toe, nj, target + toe_dir.normalized() * l3);
    }
  }
  return out;
}

double foot_skating_cm_s(const Skeleton& skel, const DoubleArray& joints, const DoubleArray& contacts, double fps) {
  check(skel, joints, "foot skating");
  const int nj = skel.n_joints;
  const int64_t nt = joints.dim(0);
  const int feet[4] = {skel.foot_left[0], skel.foot_left[1], skel.foot_right[0], skel.foot_right[1]};
  double sum = 0;
  int64_t n = 0;
  for (int64_t t = 0; t + 1 < nt; ++t)
    for (int k = 0; k < 4; ++k) {
      if (contacts.data[static_cast<size_t>(t * 4 + k)] <= 0.5) continue;
      Vec3 d = get(joints, t + 1, feet[k], nj) - get(joints, t, feet[k], nj);
      d.y() = 0;
      sum += d.norm() * fps * 100.0;
      ++n;
    }
  return n ? sum / static_cast<double>(n) : 0.0;
}

RootRise root_rise(const Skeleton& skel, const DoubleArray& joints, double rise_m) {
  check(skel, joints, "root rise");
  if (!(rise_m > 0) || !std::isfinite(rise_m))
    throw Error(fmt::format("root rise: the rise must be finite and > 0 m, got {}", rise_m));
  const int nj = skel.n_joints;
  const int64_t nt = joints.dim(0);
  if (nt < 2) throw Error(fmt::format("root rise: expected at least 2 frames, got {}", nt));
  constexpr double kFootUp = 0.05;
  const DoubleArray c = contacts_from_joints(skel, joints, skel.feet_threshold, kFootUp);
  std::vector<double> standing, all;
  const int feet[4] = {skel.foot_left[0], skel.foot_left[1], skel.foot_right[0], skel.foot_right[1]};
  double floor[4];
  for (int k = 0; k < 4; ++k) {
    floor[k] = get(joints, 0, feet[k], nj).y();
    for (int64_t t = 1; t < nt; ++t) floor[k] = std::min(floor[k], get(joints, t, feet[k], nj).y());
  }
  RootRise r;
  for (int64_t t = 0; t < nt; ++t) {
    const double y = get(joints, t, 0, nj).y();
    all.push_back(y);
    const double* ct = c.data.data() + t * 4;
    if ((ct[0] > 0 || ct[1] > 0) && (ct[2] > 0 || ct[3] > 0)) standing.push_back(y);
    bool up = true;
    for (int k = 0; k < 4; ++k) up = up && get(joints, t, feet[k], nj).y() - floor[k] > kFootUp;
    r.airborne_frames += up;
  }
  // The 90th percentile (linear between order statistics): the upright height, also in a clip
  // that spends most of its feet-down time crouched (a squat, the wind-up of a jump).
  auto upper_decile = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    const double at = 0.9 * static_cast<double>(v.size() - 1);
    const size_t i = static_cast<size_t>(at);
    return i + 1 < v.size() ? v[i] + (at - static_cast<double>(i)) * (v[i + 1] - v[i]) : v[i];
  };
  r.standing_frames = static_cast<int64_t>(standing.size());
  r.standing_m = upper_decile(standing.empty() ? all : standing);
  int64_t run = 0;
  r.max_rise_m = -INFINITY;
  for (int64_t t = 0; t < nt; ++t) {
    const double rise = all[static_cast<size_t>(t)] - r.standing_m;
    r.max_rise_m = std::max(r.max_rise_m, rise);
    run = rise >= rise_m ? run + 1 : 0;
    r.frames_above += rise >= rise_m;
    r.longest_above = std::max(r.longest_above, run);
  }
  return r;
}

}  // namespace motion

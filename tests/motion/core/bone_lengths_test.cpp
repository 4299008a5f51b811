#include "motion/core/bone_lengths.h"

#include <catch2/catch.hpp>

#include <cmath>
#include <random>

#include "motion/core/error.h"
#include "sample_clips.h"

using namespace motion;

namespace {

// A moving pose sequence with the skeleton's own bone lengths: forward kinematics of random
// rotations (up to about 0.6 rad per joint) and a drifting root.
DoubleArray random_motion(const Skeleton& skel, int n_frames, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0.0, 0.35);
  const int nj = skel.n_joints;
  DoubleArray rot({n_frames, nj, 4}), root({n_frames, 3});
  for (int t = 0; t < n_frames; ++t) {
    for (int j = 0; j < nj; ++j) {
      Eigen::Vector3d axis(g(rng), g(rng), g(rng));
      const double angle = axis.norm();
      const Eigen::Vector3d unit_axis = angle > 0 ? Eigen::Vector3d(axis / angle) : Eigen::Vector3d::UnitY();
      Eigen::Quaterniond q(Eigen::AngleAxisd(angle, unit_axis));
      double* p = rot.ptr() + (t * nj + j) * 4;
      p[0] = q.w(), p[1] = q.x(), p[2] = q.y(), p[3] = q.z();
    }
    root.data[static_cast<size_t>(t * 3)] = 0.05 * t;
    root.data[static_cast<size_t>(t * 3 + 1)] = 0.95 + 0.02 * g(rng);
    root.data[static_cast<size_t>(t * 3 + 2)] = 0.01 * t;
  }
  return forward_kinematics(skel, rot, root);
}

// Each bone of each frame scaled by a random factor in [0.7, 1.3] along its own direction, as a
// decoder's stretch: children follow their parent's new position.
DoubleArray stretch(const Skeleton& skel, const DoubleArray& joints, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> f(0.7, 1.3);
  const int nj = skel.n_joints;
  DoubleArray out = joints;
  for (int64_t t = 0; t < joints.dim(0); ++t)
    for (const auto& chain : skel.chains)
      for (size_t i = 1; i < chain.size(); ++i) {
        const int a = chain[i - 1], b = chain[i];
        const double s = f(rng);
        for (int k = 0; k < 3; ++k) {
          const double d = joints.data[static_cast<size_t>((t * nj + b) * 3 + k)] -
                           joints.data[static_cast<size_t>((t * nj + a) * 3 + k)];
          out.data[static_cast<size_t>((t * nj + b) * 3 + k)] = out.data[static_cast<size_t>((t * nj + a) * 3 + k)] + s * d;
        }
      }
  return out;
}

Eigen::Vector3d bone(const Skeleton& skel, const DoubleArray& j, int64_t t, int b) {
  const int nj = skel.n_joints;
  const double* p = j.ptr() + (t * nj + b) * 3;
  const double* q = j.ptr() + (t * nj + skel.parents[b]) * 3;
  return Eigen::Vector3d(p[0] - q[0], p[1] - q[1], p[2] - q[2]);
}

double max_abs_diff(const DoubleArray& a, const DoubleArray& b) {
  REQUIRE(a.shape == b.shape);
  double m = 0;
  for (size_t i = 0; i < a.data.size(); ++i) m = std::max(m, std::abs(a.data[i] - b.data[i]));
  return m;
}

}  // namespace

TEST_CASE("project_bone_lengths: every bone gets its target length and keeps its direction", "[bones]") {
  for (const Skeleton* skel : {&Skeleton::t2m(), &Skeleton::kit()}) {
    INFO(skel->name);
    const DoubleArray clean = random_motion(*skel, 40, 7);
    const DoubleArray stretched = stretch(*skel, clean, 11);
    // The stretch really is there (else this test could not fail).
    REQUIRE(bone_length_spread(*skel, stretched).worst_cv > 0.05);
    for (BoneLengthMode mode : {BoneLengthMode::kClip, BoneLengthMode::kSkeleton}) {
      INFO(bone_length_mode_name(mode));
      const std::vector<double> target = target_bone_lengths(*skel, stretched, mode);
      const DoubleArray fixed = project_bone_lengths(*skel, stretched, mode);
      REQUIRE(fixed.shape == stretched.shape);
      for (int64_t t = 0; t < fixed.dim(0); ++t) {
        for (int k = 0; k < 3; ++k)  // the root does not move
          REQUIRE(fixed.data[static_cast<size_t>(t * skel->n_joints * 3 + k)] ==
                  stretched.data[static_cast<size_t>(t * skel->n_joints * 3 + k)]);
        for (int b = 1; b < skel->n_joints; ++b) {
          const Eigen::Vector3d after = bone(*skel, fixed, t, b), before = bone(*skel, stretched, t, b);
          REQUIRE(std::abs(after.norm() - target[static_cast<size_t>(b)]) < 1e-5);
          REQUIRE(after.normalized().dot(before.normalized()) > 1 - 1e-9);
        }
      }
      CHECK(bone_length_spread(*skel, fixed).worst_cv < 1e-9);
    }
  }
}

TEST_CASE("target_bone_lengths: clip medians, or the skeleton scaled to the clip", "[bones]") {
  const Skeleton& skel = Skeleton::t2m();
  // 5 frames whose left forearm (bone 20) measures 1, 2, 3, 4, 100 x its target: median 3x.
  DoubleArray j = random_motion(skel, 5, 3);
  for (int64_t t = 0; t < 5; ++t) {
    const double f[5] = {1, 2, 3, 4, 100};
    const Eigen::Vector3d d = bone(skel, j, t, 20);
    for (int k = 0; k < 3; ++k)
      j.data[static_cast<size_t>((t * 22 + 20) * 3 + k)] = j.data[static_cast<size_t>((t * 22 + 18) * 3 + k)] + f[t] * d[k];
  }
  const std::vector<double> med = target_bone_lengths(skel, j, BoneLengthMode::kClip);
  CHECK(med[20] == Approx(3 * skel.bone_lengths[20]).epsilon(1e-9));
  CHECK(med[18] == Approx(skel.bone_lengths[18]).epsilon(1e-9));
  CHECK(med[0] == 0.0);
  const std::vector<double> sk = target_bone_lengths(skel, j, BoneLengthMode::kSkeleton);
  double sum_skel = 0;
  for (int b = 1; b < 22; ++b) sum_skel += skel.bone_lengths[static_cast<size_t>(b)];
  const double s = (sum_skel + 2 * skel.bone_lengths[20]) / sum_skel;
  for (int b = 1; b < 22; ++b) CHECK(sk[static_cast<size_t>(b)] == Approx(s * skel.bone_lengths[static_cast<size_t>(b)]).epsilon(1e-9));
  // An even frame count takes the mean of the two middle values: 2 and 3 -> 2.5.
  DoubleArray four({4, 22, 3});
  std::copy(j.data.begin(), j.data.begin() + 4 * 66, four.data.begin());
  CHECK(median_bone_lengths(skel, four)[20] == Approx(2.5 * skel.bone_lengths[20]).epsilon(1e-9));
}

TEST_CASE("project_bone_lengths leaves constant-length motion unchanged", "[bones]") {
  const Skeleton& skel = Skeleton::t2m();
  const DoubleArray clean = random_motion(skel, 30, 5);
  CHECK(max_abs_diff(project_bone_lengths(skel, clean, BoneLengthMode::kClip), clean) < 1e-12);
  CHECK(max_abs_diff(project_bone_lengths(skel, clean, BoneLengthMode::kSkeleton), clean) < 1e-12);
  CHECK(max_abs_diff(project_bone_lengths(skel, clean, BoneLengthMode::kOff), clean) == 0.0);
  // Projecting twice is projecting once.
  const DoubleArray once = project_bone_lengths(skel, stretch(skel, clean, 2), BoneLengthMode::kClip);
  CHECK(max_abs_diff(project_bone_lengths(skel, once, BoneLengthMode::kClip), once) < 1e-12);
  // The float overload agrees with the double one to float rounding.
  FloatArray f(once.shape);
  for (size_t i = 0; i < f.data.size(); ++i) f.data[i] = static_cast<float>(once.data[i]);
  const FloatArray pf = project_bone_lengths(skel, f, BoneLengthMode::kClip);
  double m = 0;
  for (size_t i = 0; i < f.data.size(); ++i) m = std::max(m, std::abs(double(pf.data[i]) - double(f.data[i])));
  CHECK(m < 1e-5);
}

TEST_CASE("project_bone_lengths leaves HumanML3D's own joints unchanged", "[bones][golden]") {
  const Skeleton& skel = Skeleton::t2m();
  for (const auto& c : sample_clips::load_all()) {
    INFO(c.id);
    const DoubleArray j = sample_clips::to_double(c.joints);
    const DoubleArray p = project_bone_lengths(skel, j, BoneLengthMode::kClip);
    CHECK(max_abs_diff(p, j) < 1e-5);
    // The clip median is the canonical skeleton (spec 12.2), so both modes agree.
    CHECK(max_abs_diff(project_bone_lengths(skel, j, BoneLengthMode::kSkeleton), p) < 1e-5);
    CHECK(bone_length_spread(skel, j).worst_cv < 1e-5);
  }
}

TEST_CASE("project_bone_lengths: a zero-length bone keeps the previous frame's direction", "[bones]") {
  const Skeleton& skel = Skeleton::t2m();
  DoubleArray j = random_motion(skel, 3, 9);
  // Frame 1: the left wrist (20) on its elbow (18).
  for (int k = 0; k < 3; ++k) j.data[static_cast<size_t>((22 + 20) * 3 + k)] = j.data[static_cast<size_t>((22 + 18) * 3 + k)];
  const std::vector<double> len = target_bone_lengths(skel, random_motion(skel, 3, 9), BoneLengthMode::kClip);
  const DoubleArray p = project_bone_lengths(skel, j, len);
  CHECK(bone(skel, p, 1, 20).norm() == Approx(len[20]).epsilon(1e-9));
  CHECK(bone(skel, p, 1, 20).normalized().dot(bone(skel, j, 0, 20).normalized()) == Approx(1.0).epsilon(1e-12));
}

TEST_CASE("bone-length functions reject bad input with clear messages", "[bones][errors]") {
  const Skeleton& skel = Skeleton::t2m();
  using Catch::Matchers::Contains;
  CHECK_THROWS_WITH(project_bone_lengths(skel, DoubleArray({4, 21, 3}), BoneLengthMode::kClip),
                    "bone-length projection: expected joints [T, 22, 3] with T >= 1 (t2m skeleton), got (4, 21, 3)");
  CHECK_THROWS_WITH(project_bone_lengths(skel, DoubleArray({0, 22, 3}), BoneLengthMode::kClip),
                    Contains("got (0, 22, 3)"));
  CHECK_THROWS_WITH(bone_length_spread(skel, DoubleArray({4, 22})),
                    "bone lengths: expected joints [T, 22, 3] with T >= 1 (t2m skeleton), got (4, 22)");
  DoubleArray nan = random_motion(skel, 3, 1);
  nan.data[(2 * 22 + 5) * 3 + 1] = std::nan("");
  CHECK_THROWS_WITH(project_bone_lengths(skel, nan, BoneLengthMode::kClip),
                    "bone-length projection: joints contain a non-finite value nan at frame 2, joint 5");
  const DoubleArray ok = random_motion(skel, 3, 1);
  CHECK_THROWS_WITH(project_bone_lengths(skel, ok, std::vector<double>(21, 0.1)),
                    "bone-length projection: expected 22 target lengths (t2m skeleton), got 21");
  std::vector<double> bad(22, 0.1);
  bad[19] = -0.2;
  CHECK_THROWS_WITH(project_bone_lengths(skel, ok, bad),
                    "bone-length projection: target length of bone 19 ('right_elbow') must be finite and > 0, got -0.2");
  CHECK_THROWS_WITH(parse_bone_length_mode("median"),
                    "bone lengths: unknown mode 'median' (expected clip, skeleton or off)");
  CHECK(parse_bone_length_mode("clip") == BoneLengthMode::kClip);
  CHECK(parse_bone_length_mode("off") == BoneLengthMode::kOff);
  CHECK(parse_bone_length_mode("skeleton") == BoneLengthMode::kSkeleton);
  CHECK_THROWS_WITH(target_bone_lengths(skel, ok, BoneLengthMode::kOff), "bone lengths: mode 'off' has no target lengths");
}

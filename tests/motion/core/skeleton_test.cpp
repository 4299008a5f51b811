#include "motion/core/skeleton.h"

#include <catch2/catch.hpp>

#include <cmath>
#include <random>

#include "motion/core/error.h"
#include "sample_clips.h"

using namespace motion;

TEST_CASE("t2m skeleton has HumanML3D's joints and constants", "[skeleton]") {
  const Skeleton& s = Skeleton::t2m();
  CHECK(s.n_joints == 22);
  CHECK(s.feature_dim() == 263);
  CHECK(s.parents == std::vector<int>{-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14,
                                      16, 17, 18, 19});
  CHECK(s.joint_names[0] == "pelvis");
  CHECK(s.joint_names[17] == "right_shoulder");
  CHECK(s.face_joints == std::array<int, 4>{2, 1, 17, 16});
  CHECK(s.foot_left == std::array<int, 2>{7, 10});
  CHECK(s.foot_right == std::array<int, 2>{8, 11});
  CHECK(s.leg_idx1 == 5);
  CHECK(s.leg_idx2 == 8);
  CHECK(s.bone_lengths[5] + s.bone_lengths[8] == Approx(0.8158316).margin(1e-7));
  CHECK(s.raw_offsets[10] == Eigen::Vector3d(0, 0, 1));
  CHECK(s.raw_offsets[13] == Eigen::Vector3d(1, 0, 0));
  CHECK(s.mirror_of(1) == 2);
  CHECK(s.mirror_of(21) == 20);
  CHECK(s.mirror_of(9) == 9);
  CHECK(s.fps == 20.0);
  CHECK(&Skeleton::by_feature_dim(263) == &s);
  CHECK(&Skeleton::by_joint_count(22) == &s);
  CHECK_NOTHROW(s.validate());
}

TEST_CASE("kit skeleton has KIT-ML's 21 joints", "[skeleton][kit]") {
  const Skeleton& s = Skeleton::kit();
  CHECK(s.n_joints == 21);
  CHECK(s.feature_dim() == 251);
  CHECK(s.parents == std::vector<int>{-1, 0, 1, 2, 3, 3, 5, 6, 3, 8, 9, 0, 11, 12, 13, 14, 0, 16,
                                      17, 18, 19});
  CHECK(s.face_joints == std::array<int, 4>{11, 16, 5, 8});
  CHECK(s.foot_left == std::array<int, 2>{19, 20});
  CHECK(s.foot_right == std::array<int, 2>{14, 15});
  CHECK(s.leg_idx1 == 17);
  CHECK(s.leg_idx2 == 18);
  CHECK(s.fps == 12.5);
  CHECK(s.feet_threshold == 0.05);
  CHECK(&Skeleton::by_feature_dim(251) == &s);
  CHECK(&Skeleton::by_joint_count(21) == &s);
  CHECK_NOTHROW(s.validate());
}

TEST_CASE("new_joints bone lengths match the t2m target lengths (spec 12.2)", "[skeleton][golden]") {
  const Skeleton& s = Skeleton::t2m();
  for (const auto& c : sample_clips::load_all()) {
    INFO("clip " << c.id);
    double err = 0;
    const int64_t N = c.joints.dim(0);
    for (int64_t t = 0; t < N; ++t)
      for (int j = 1; j < 22; ++j) {
        const float* a = c.joints.ptr() + (t * 22 + j) * 3;
        const float* b = c.joints.ptr() + (t * 22 + s.parents[j]) * 3;
        const double dx = a[0] - b[0], dy = a[1] - b[1], dz = a[2] - b[2];
        err = std::max(err, std::abs(std::sqrt(dx * dx + dy * dy + dz * dz) - s.bone_lengths[j]));
      }
    CHECK(err <= 1e-5);
  }
}

TEST_CASE("forward and inverse kinematics round trip", "[skeleton]") {
  const Skeleton& s = Skeleton::t2m();
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1, 1);
  const int T = 6, J = 22;
  DoubleArray rot({T, J, 4}), root({T, 3});
  for (int64_t i = 0; i < T * J; ++i) {
    Eigen::Quaterniond q(u(rng), u(rng), u(rng), u(rng));
    q.normalize();
    rot.data[4 * i] = q.w(), rot.data[4 * i + 1] = q.x(), rot.data[4 * i + 2] = q.y(),
                 rot.data[4 * i + 3] = q.z();
  }
  for (auto& x : root.data) x = u(rng);
  const DoubleArray P = forward_kinematics(s, rot, root);
  REQUIRE(P.shape == Shape{T, J, 3});
  // Bone lengths are the target lengths; the root is where we put it.
  for (int t = 0; t < T; ++t) {
    CHECK(P.data[t * J * 3] == root.data[3 * t]);
    for (int j = 1; j < J; ++j) {
      const Eigen::Map<const Eigen::Vector3d> a(P.ptr() + (t * J + j) * 3);
      const Eigen::Map<const Eigen::Vector3d> b(P.ptr() + (t * J + s.parents[j]) * 3);
      CHECK((a - b).norm() == Approx(s.bone_lengths[j]).epsilon(1e-12));
    }
  }
  // FK of the IK rotations rebuilds the same joints (with or without smoothing: the root
  // rotation cancels along every chain).
  for (bool smooth : {false, true}) {
    const DoubleArray q = inverse_kinematics(s, P, smooth);
    REQUIRE(q.shape == Shape{T, J, 4});
    CHECK(q.data[0] == 1.0);  // r[0] = identity
    CHECK(sample_clips::max_abs_diff(forward_kinematics(s, q, root), P) <= 1e-12);
  }
  // A hand-checked pose: the identity puts each joint at parent + raw offset * length.
  DoubleArray ident({1, J, 4}), zero({1, 3});
  for (int j = 0; j < J; ++j) ident.data[4 * j] = 1.0;
  const DoubleArray rest = forward_kinematics(s, ident, zero);
  CHECK(rest.data[3 * 1] == Approx(s.bone_lengths[1]));   // left hip at +x
  CHECK(rest.data[3 * 2] == Approx(-s.bone_lengths[2]));  // right hip at -x
  CHECK(rest.data[3 * 4 + 1] == Approx(-s.bone_lengths[4]));
}

TEST_CASE("symmetric skeleton averages left and right bones", "[skeleton]") {
  const Skeleton s = Skeleton::t2m().with_symmetric_lengths();
  CHECK(s.bone_lengths[1] == s.bone_lengths[2]);
  CHECK(s.bone_lengths[1] == Approx(0.5 * (0.1030740 + 0.1098834)));
  CHECK(s.bone_lengths[3] == Skeleton::t2m().bone_lengths[3]);
  CHECK_NOTHROW(s.validate());
}

TEST_CASE("skeleton validate names the bad field", "[skeleton]") {
  Skeleton s = Skeleton::t2m();
  s.bone_lengths.pop_back();
  CHECK_THROWS_WITH(s.validate(), Catch::Contains("bone_lengths"));
  s = Skeleton::t2m();
  s.raw_offsets[13] = Eigen::Vector3d(0, 1, 0);
  CHECK_THROWS_WITH(s.validate(), Catch::Contains("mirror images"));
  s = Skeleton::t2m();
  s.parents[4] = 2;
  CHECK_THROWS_WITH(s.validate(), Catch::Contains("parent of joint 4"));
  CHECK_THROWS_WITH(Skeleton::by_feature_dim(100), Catch::Contains("263"));
  CHECK_THROWS_AS(forward_kinematics(Skeleton::t2m(), DoubleArray({2, 21, 4}), DoubleArray({2, 3})),
                  Error);
}

#include "motion/interchange/foot_cleanup.h"

#include <catch2/catch.hpp>

#include <filesystem>

#include "motion/data/synthetic.h"
#include "motion/io/npy.h"
#include "test_data.h"

using namespace motion;
using motion::synth::Family;
using motion::synth::family_name;
using motion::synth::generate_joints;
using motion::synth::sample_clip;

TEST_CASE("fix_feet lowers foot skating and keeps bone lengths on the samples", "[feet][golden]") {
  const auto& skel = Skeleton::t2m();
  const auto root = bipo_test::data_path("humanml3d-samples");
  int n = 0;
  for (const auto& e : std::filesystem::directory_iterator(root + "/new_joints")) {
    const std::string id = e.path().stem().string();
    INFO(id);
    const DoubleArray joints = read_npy_f64(e.path().string());
    const FloatArray feats = read_npy_f32(root + "/new_joint_vecs/" + id + ".npy");
    const DoubleArray contacts = contacts_from_features(feats);
    REQUIRE(contacts.dim(0) == joints.dim(0));
    const DoubleArray fixed = fix_feet(skel, joints, contacts);
    const double before = foot_skating_cm_s(skel, joints, contacts, 20.0);
    const double after = foot_skating_cm_s(skel, fixed, contacts, 20.0);
    CHECK(after < 0.5 * before);
    for (int64_t t = 0; t < joints.dim(0); ++t)
      for (int j = 1; j < 22; ++j) {
        auto len = [&](const DoubleArray& a) {
          const double* p = a.ptr() + (t * 22 + j) * 3;
          const double* q = a.ptr() + (t * 22 + skel.parents[j]) * 3;
          return std::sqrt((p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]) + (p[2] - q[2]) * (p[2] - q[2]));
        };
        REQUIRE(len(fixed) == Approx(len(joints)).margin(1e-6));
      }
    // Joints outside the legs never move.
    for (int64_t t = 0; t < joints.dim(0); ++t)
      for (int j : {0, 3, 6, 9, 12, 15, 16, 17, 20, 21})
        for (int k = 0; k < 3; ++k)
          REQUIRE(fixed.data[static_cast<size_t>((t * 22 + j) * 3 + k)] == joints.data[static_cast<size_t>((t * 22 + j) * 3 + k)]);
    ++n;
  }
  CHECK(n >= 3);
}

TEST_CASE("contacts_from_joints follows the feature pipeline threshold", "[feet]") {
  const auto& skel = Skeleton::t2m();
  DoubleArray j({3, 22, 3});
  // Left ankle moves 0.05 m per frame (0.0025 m^2 > 0.002): no contact; all else still.
  for (int t = 0; t < 3; ++t) j.data[static_cast<size_t>((t * 22 + 7) * 3)] = 0.05 * t;
  const DoubleArray c = contacts_from_joints(skel, j);
  CHECK(c.data[0] == 0.0);  // left ankle
  CHECK(c.data[1] == 1.0);  // left foot
  CHECK(c.data[2] == 1.0);
  CHECK(c.data[8] == c.data[4]);  // last frame repeats
}

TEST_CASE("contacts_from_joints on HumanML3D's joints equals the features' contact channels", "[feet][golden]") {
  const auto& skel = Skeleton::t2m();
  const auto root = bipo_test::data_path("humanml3d-samples");
  int n = 0;
  for (const auto& e : std::filesystem::directory_iterator(root + "/new_joints")) {
    const std::string id = e.path().stem().string();
    INFO(id);
    const DoubleArray joints = read_npy_f64(e.path().string());
    const FloatArray feats = read_npy_f32(root + "/new_joint_vecs/" + id + ".npy");
    const DoubleArray given = contacts_from_features(feats);
    const DoubleArray ours = contacts_from_joints(skel, joints);
    REQUIRE(ours.shape == given.shape);
    // Row t of the features uses frames t and t+1 of the processed clip (spec 4.5); new_joints
    // lacks the clip's last frame, so its last row cannot be recomputed (it repeats the one before).
    const int64_t rows = joints.dim(0) - 1;
    int64_t on = 0, off = 0;
    for (int64_t t = 0; t < rows; ++t)
      for (int k = 0; k < 4; ++k) {
        INFO("row " << t << ", foot joint " << k);
        REQUIRE(ours.data[static_cast<size_t>(t * 4 + k)] == given.data[static_cast<size_t>(t * 4 + k)]);
        (given.data[static_cast<size_t>(t * 4 + k)] > 0.5 ? on : off) += 1;
      }
    CHECK(on > 0);  // both labels occur, so the comparison means something
    CHECK(off > 0);
    // Cleaning with the recomputed contacts never raises the skating they measure.
    const DoubleArray fixed = fix_feet(skel, joints, ours);
    CHECK(foot_skating_cm_s(skel, fixed, ours, 20.0) <= foot_skating_cm_s(skel, joints, ours, 20.0));
    ++n;
  }
  CHECK(n >= 3);
}

TEST_CASE("contacts_from_joints: the optional height test", "[feet]") {
  const auto& skel = Skeleton::t2m();
  // The left foot (10) glides slowly 0.3 m above its lowest point from frame 2 on; all else still.
  DoubleArray j({6, 22, 3});
  for (int t = 0; t < 6; ++t) {
    j.data[static_cast<size_t>((t * 22 + 10) * 3)] = 0.01 * t;
    j.data[static_cast<size_t>((t * 22 + 10) * 3 + 1)] = t >= 2 ? 0.3 : 0.0;
  }
  const DoubleArray plain = contacts_from_joints(skel, j);
  const DoubleArray high = contacts_from_joints(skel, j, 0.002, 0.1);
  // Frame 1 -> 2 rises 0.3 m: no contact either way.
  CHECK(plain.data[1 * 4 + 1] == 0.0);
  CHECK(high.data[1 * 4 + 1] == 0.0);
  CHECK(plain.data[0 * 4 + 1] == 1.0);
  CHECK(high.data[0 * 4 + 1] == 1.0);  // at its lowest point
  for (int t = 2; t < 5; ++t) {
    CHECK(plain.data[static_cast<size_t>(t * 4 + 1)] == 1.0);  // slow enough for HumanML3D's rule
    CHECK(high.data[static_cast<size_t>(t * 4 + 1)] == 0.0);   // but 0.3 m up
    CHECK(high.data[static_cast<size_t>(t * 4)] == 1.0);       // the ankle stays on its floor
  }
  CHECK_THROWS_WITH(contacts_from_joints(skel, j, 0.002, -1.0),
                    "foot contacts: max height must be finite and >= 0 (0 = no height test), got -1");
  CHECK_THROWS_WITH(contacts_from_joints(skel, j, 0.0), "foot contacts: threshold must be finite and > 0, got 0");
  CHECK_THROWS_WITH(contacts_from_joints(skel, DoubleArray({6, 21, 3})),
                    "foot contacts: expected joints [T, 22, 3], got (6, 21, 3)");
}

namespace {

// A synthetic clip's joints, with every joint lifted by `lift` m over frames [t0, t1).
DoubleArray lifted(const DoubleArray& j, int64_t t0, int64_t t1, double lift) {
  DoubleArray out = j;
  for (int64_t t = t0; t < t1; ++t)
    for (int k = 0; k < 22; ++k) out.data[static_cast<size_t>((t * 22 + k) * 3 + 1)] += lift;
  return out;
}

}  // namespace

TEST_CASE("root_rise: a body lifted off a standing clip counts its frames", "[feet][rise]") {
  const auto& skel = Skeleton::t2m();
  const DoubleArray still = generate_joints(sample_clip(Family::kWaveLeft, 1001));
  const int64_t nt = still.dim(0);
  REQUIRE(nt > 40);
  const RootRise base = root_rise(skel, still);
  CHECK(base.standing_frames == nt);
  CHECK(base.frames_above == 0);
  CHECK(base.airborne_frames == 0);
  CHECK(base.standing_m > 0.8);
  CHECK(base.standing_m < 1.1);
  // Lifted 15 cm for 5 frames: a jump's flight. The frames next to the jump move too fast to be
  // contacts, the standing height stays the still one.
  const RootRise hop = root_rise(skel, lifted(still, 20, 25, 0.15));
  CHECK(hop.frames_above == 5);
  CHECK(hop.longest_above == 5);
  CHECK(hop.airborne_frames == 5);
  CHECK(hop.standing_m == Approx(base.standing_m).margin(0.002));
  CHECK(hop.max_rise_m == Approx(0.15 + base.max_rise_m).margin(0.003));
  // Two hops of 3 and 4 frames: 7 above, longest 4.
  const RootRise two = root_rise(skel, lifted(lifted(still, 10, 13, 0.12), 30, 34, 0.12));
  CHECK(two.frames_above == 7);
  CHECK(two.longest_above == 4);
  // 8 cm: the feet are off the floor (over 5 cm) but the root is under the 10 cm rise.
  const RootRise low = root_rise(skel, lifted(still, 20, 25, 0.08));
  CHECK(low.frames_above == 0);
  CHECK(low.airborne_frames == 5);
  CHECK(root_rise(skel, lifted(still, 20, 25, 0.08), 0.05).frames_above == 5);
}

TEST_CASE("root_rise: the synthetic jump flies, walking and squatting do not", "[feet][rise]") {
  const auto& skel = Skeleton::t2m();
  for (uint64_t seed : {1001, 1002, 1003}) {
    INFO(seed);
    const RootRise jump = root_rise(skel, generate_joints(sample_clip(Family::kJump, seed)));
    CHECK(jump.longest_above >= 3);
    CHECK(jump.airborne_frames >= 3);
    for (Family f : {Family::kWalk, Family::kSquat, Family::kWaveRight}) {
      INFO(family_name(f));
      const RootRise r = root_rise(skel, generate_joints(sample_clip(f, seed)));
      CHECK(r.frames_above == 0);
      CHECK(r.airborne_frames == 0);
    }
  }
}

TEST_CASE("root_rise: real captured clips stand at a human pelvis height", "[feet][rise][golden]") {
  const auto& skel = Skeleton::t2m();
  const auto root = bipo_test::data_path("humanml3d-samples");
  int n = 0;
  for (const auto& e : std::filesystem::directory_iterator(root + "/new_joints")) {
    INFO(e.path().string());
    const RootRise r = root_rise(skel, read_npy_f64(e.path().string()));
    CHECK(r.standing_frames > 0);
    CHECK(r.standing_m > 0.7);
    CHECK(r.standing_m < 1.2);
    CHECK(r.longest_above <= r.frames_above);
    ++n;
  }
  CHECK(n >= 3);
}

TEST_CASE("root_rise: bad arguments are errors", "[feet][rise]") {
  const auto& skel = Skeleton::t2m();
  CHECK_THROWS_WITH(root_rise(skel, DoubleArray({1, 22, 3})), "root rise: expected at least 2 frames, got 1");
  CHECK_THROWS_WITH(root_rise(skel, DoubleArray({4, 22, 3}), 0.0), "root rise: the rise must be finite and > 0 m, got 0");
}

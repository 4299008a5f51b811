#include "motion/core/features.h"

#include <catch2/catch.hpp>

#include <cmath>
#include <random>

#include "motion/core/error.h"
#include "motion/core/mirror.h"
#include "motion/core/record.h"
#include "motion/core/skeleton.h"
#include "motion/io/npy.h"
#include "sample_clips.h"
#include "test_data.h"

using namespace motion;
using sample_clips::max_abs_diff;
using sample_clips::max_diff;
using sample_clips::to_double;

namespace {

// Feature groups of spec 4.11 for J joints: [begin, end) dims.
struct Group {
  const char* name;
  int begin, end;
};
std::vector<Group> groups(int J) {
  const int rot0 = 4 + 3 * (J - 1), vel0 = 4 + 9 * (J - 1), D = 12 * J - 1;
  return {{"rot_vel", 0, 1}, {"lin_vel", 1, 3},      {"root_y", 3, 4},   {"ric", 4, rot0},
          {"rot6d", rot0, vel0}, {"local_vel", vel0, D - 4}, {"foot", D - 4, D}};
}

// A smooth synthetic motion made with forward kinematics: every joint swings about its own
// axis with its own phase, the root turns and travels. Bone lengths are the skeleton's.
DoubleArray synthetic_motion(const Skeleton& skel, int T, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const int J = skel.n_joints;
  DoubleArray rot({T, J, 4}), root({T, 3});
  std::vector<Eigen::Vector3d> axis(J);
  std::vector<double> amp(J), phase(J), freq(J);
  for (int j = 0; j < J; ++j) {
    axis[j] = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
    amp[j] = 0.15 + 0.25 * std::abs(u(rng));
    phase[j] = 3.0 * u(rng);
    freq[j] = 0.1 + 0.1 * std::abs(u(rng));
  }
  for (int t = 0; t < T; ++t) {
    for (int j = 0; j < J; ++j) {
      Eigen::Quaterniond q;
      if (j == 0) {
        q = Eigen::AngleAxisd(0.6 + 0.02 * t + 0.3 * std::sin(0.05 * t), Eigen::Vector3d::UnitY());
      } else {
        q = Eigen::AngleAxisd(amp[j] * std::sin(freq[j] * t + phase[j]), axis[j]);
      }
      double* o = rot.ptr() + (t * J + j) * 4;
      o[0] = q.w(), o[1] = q.x(), o[2] = q.y(), o[3] = q.z();
    }
    const double scale = skel.bone_lengths[skel.leg_idx1] + skel.bone_lengths[skel.leg_idx2];
    root.data[3 * t] = scale * (0.02 * t + 0.1 * std::sin(0.1 * t));
    root.data[3 * t + 1] = scale * (1.1 + 0.05 * std::sin(0.3 * t));
    root.data[3 * t + 2] = scale * (0.5 + 0.015 * t);
  }
  return forward_kinematics(skel, rot, root);
}

}  // namespace

TEST_CASE("recover_joints matches new_joints on every sample clip (spec 12.1)", "[features][golden]") {
  for (const auto& c : sample_clips::load_all()) {
    INFO("clip " << c.id);
    const FloatArray j = recover_joints(c.features);
    REQUIRE(j.shape == c.joints.shape);
    CHECK(max_abs_diff(j, c.joints) <= 1e-5);
    const DoubleArray jd = recover_joints(to_double(c.features));
    CHECK(max_abs_diff(jd, c.joints) <= 1e-5);
  }
}

TEST_CASE("extract_features re-encodes every sample clip with the rebuilt last frame (spec 12.3)",
          "[features][golden]") {
  for (const auto& c : sample_clips::load_all()) {
    INFO("clip " << c.id);
    const DoubleArray F = to_double(c.features);
    const DoubleArray P = sample_clips::with_rebuilt_last_frame(F, to_double(c.joints), 22);
    const DoubleArray E = extract_features(P);
    REQUIRE(E.shape == F.shape);
    const int64_t N = F.dim(0);
    for (const auto& g : groups(22)) {
      const double err = max_diff(E, F, 0, N, g.begin, g.end);
      INFO("group " << g.name << " max error " << err);
      if (std::string(g.name) == "foot")
        CHECK(err == 0.0);
      else
        CHECK(err <= 1e-4);
    }
    // The float32 path gives the same answer to float precision.
    FloatArray Pf(P.shape);
    for (int64_t i = 0; i < P.numel(); ++i) Pf.data[i] = static_cast<float>(P.data[i]);
    const FloatArray Ef = extract_features(Pf);
    CHECK(max_diff(Ef, F, 0, N, 0, 259) <= 1e-4);
    CHECK(max_diff(Ef, F, 0, N, 259, 263) == 0.0);
  }
}

TEST_CASE("extract_features from new_joints alone meets the tail tolerances (spec 12.4)",
          "[features][golden]") {
  for (const auto& c : sample_clips::load_all()) {
    INFO("clip " << c.id);
    const DoubleArray E = extract_features(to_double(c.joints));
    const int64_t N = c.features.dim(0);
    REQUIRE(E.dim(0) == N - 1);
    const int64_t head_end = std::max<int64_t>(0, N - 81);  // rows 0 .. N-82
    CHECK(max_diff(E, c.features, 0, head_end, 0, 259) <= 1e-4);
    CHECK(max_diff(E, c.features, 0, head_end, 259, 263) == 0.0);
    CHECK(max_diff(E, c.features, head_end, N - 1, 0, 259) <= 0.05);
    CHECK(max_diff(E, c.features, head_end, N - 1, 259, 263) == 0.0);
  }
}

TEST_CASE("features are invariant to scale yaw and translation (spec 12.6)", "[features][golden]") {
  for (const auto& c : sample_clips::load_all()) {
    INFO("clip " << c.id);
    const DoubleArray F = to_double(c.features);
    const DoubleArray P = sample_clips::with_rebuilt_last_frame(F, to_double(c.joints), 22);
    const DoubleArray E = extract_features(P);
    for (double theta : {0.7, -2.1, 3.0}) {
      DoubleArray Q(P.shape);
      const double s = 1.3, cs = std::cos(theta), sn = std::sin(theta);
      for (int64_t i = 0; i < P.numel(); i += 3) {
        const double x = P.data[i], y = P.data[i + 1], z = P.data[i + 2];
        Q.data[i] = s * (cs * x + sn * z) + 0.4;
        Q.data[i + 1] = s * y - 0.25;
        Q.data[i + 2] = s * (-sn * x + cs * z) + 1.7;
      }
      CHECK(max_abs_diff(extract_features(Q), E) <= 1e-9);
    }
  }
}

TEST_CASE("recover_joints_from_rot agrees with recover_joints on the samples", "[features][golden]") {
  for (const auto& c : sample_clips::load_all()) {
    INFO("clip " << c.id);
    const FloatArray a = recover_joints_from_rot(c.features);
    REQUIRE(a.shape == c.joints.shape);
    CHECK(max_abs_diff(a, c.joints) <= 1e-5);
  }
}

TEST_CASE("recover_root starts at the origin facing +Z", "[features][golden]") {
  for (const auto& c : sample_clips::load_all()) {
    DoubleArray rot, pos;
    recover_root(to_double(c.features), &rot, &pos);
    REQUIRE(rot.shape == Shape{c.features.dim(0), 4});
    REQUIRE(pos.shape == Shape{c.features.dim(0), 3});
    CHECK(rot.data[0] == 1.0);
    CHECK(rot.data[2] == 0.0);
    CHECK(pos.data[0] == 0.0);
    CHECK(pos.data[2] == 0.0);
    CHECK(pos.data[1] == Approx(c.features.data[3]));
  }
}

TEST_CASE("t2m synthetic motion survives features to joints to features", "[features]") {
  const Skeleton& skel = Skeleton::t2m();
  const DoubleArray P = synthetic_motion(skel, 90, 7);
  const DoubleArray F = extract_features(P);
  const DoubleArray J = recover_joints(F);
  const DoubleArray P2 = sample_clips::with_rebuilt_last_frame(F, J, skel.n_joints);
  CHECK(max_abs_diff(extract_features(P2), F) <= 1e-9);
}

TEST_CASE("KIT synthetic motion survives features to joints to features", "[features][kit]") {
  const Skeleton& skel = Skeleton::kit();
  REQUIRE(skel.feature_dim() == 251);
  const DoubleArray P = synthetic_motion(skel, 120, 11);
  FeatureOptions opt;
  opt.skeleton = &skel;
  const DoubleArray F = extract_features(P, opt);
  REQUIRE(F.shape == Shape{119, 251});
  const DoubleArray J = recover_joints(F, skel);
  REQUIRE(J.shape == Shape{119, 21, 3});
  // The recovered joints keep KIT's bone lengths...
  double bone_err = 0;
  for (int64_t t = 0; t < J.dim(0); ++t)
    for (int j = 1; j < 21; ++j) {
      const double* a = J.ptr() + (t * 21 + j) * 3;
      const double* b = J.ptr() + (t * 21 + skel.parents[j]) * 3;
      const double len = std::sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) +
                                   (a[2] - b[2]) * (a[2] - b[2]));
      bone_err = std::max(bone_err, std::abs(len - skel.bone_lengths[j]));
    }
  CHECK(bone_err <= 1e-9);
  // ... and encode back to the same features, all rows and every dim.
  const DoubleArray P2 = sample_clips::with_rebuilt_last_frame(F, J, skel.n_joints);
  CHECK(max_abs_diff(extract_features(P2, opt), F) <= 1e-9);
  // The rotation channels rebuild the same joints.
  CHECK(max_abs_diff(recover_joints_from_rot(F, skel), J) <= 1e-9);
}

TEST_CASE("extract_features rejects bad input with the expected and actual shape", "[features]") {
  CHECK_THROWS_WITH(extract_features(FloatArray({5, 21, 3})),
                    Catch::Contains("expected joints [T, 22, 3]") && Catch::Contains("(5, 21, 3)"));
  CHECK_THROWS_WITH(extract_features(FloatArray({1, 22, 3})), Catch::Contains("T >= 2"));
  FloatArray nan_joints({4, 22, 3});
  nan_joints.data[3 * 22 + 5] = std::nanf("");
  CHECK_THROWS_WITH(extract_features(nan_joints), Catch::Contains("non-finite"));
  CHECK_THROWS_WITH(extract_features(FloatArray({4, 22, 3})), Catch::Contains("zero length"));
  CHECK_THROWS_WITH(recover_joints(FloatArray({4, 251})),
                    Catch::Contains("expected features [N, 263]") && Catch::Contains("(4, 251)"));
  FeatureOptions bad;
  bad.skeleton = nullptr;
  CHECK_THROWS_WITH(bad.validate(), Catch::Contains("skeleton"));
  bad = FeatureOptions{};
  bad.feet_threshold = std::nan("");
  CHECK_THROWS_WITH(bad.validate(), Catch::Contains("feet_threshold"));
  CHECK_NOTHROW(FeatureOptions{}.validate());
}

TEST_CASE("two frames give one feature row", "[features]") {
  const DoubleArray P = synthetic_motion(Skeleton::t2m(), 2, 9);
  const DoubleArray F = extract_features(P);
  REQUIRE(F.shape == Shape{1, 263});
  const DoubleArray J = recover_joints(F);
  CHECK(J.shape == Shape{1, 22, 3});
  const DoubleArray P2 = sample_clips::with_rebuilt_last_frame(F, J, 22);
  CHECK(max_abs_diff(extract_features(P2), F) <= 1e-9);
}

TEST_CASE("a bone exactly against its rest direction gives finite features", "[features]") {
  // The reference's qbetween is NaN there; ours takes the half turn. Raise the left forearm
  // straight up (rest direction is down) on an otherwise still, walking pose.
  const Skeleton& skel = Skeleton::t2m();
  const int T = 30, J = 22;
  DoubleArray rot({T, J, 4}), root({T, 3});
  for (int t = 0; t < T; ++t) {
    for (int j = 0; j < J; ++j) rot.data[(t * J + j) * 4] = 1.0;
    double* q18 = rot.ptr() + (t * J + 18) * 4;  // half turn about z at the left elbow bone
    q18[0] = 0.0, q18[3] = 1.0;
    root.data[3 * t + 1] = 1.0;
    root.data[3 * t + 2] = 0.03 * t;
  }
  const DoubleArray P = forward_kinematics(skel, rot, root);
  const DoubleArray F = extract_features(P);
  bool finite = true;
  for (double v : F.data) finite &= std::isfinite(v);
  CHECK(finite);
  // The rotation channels still place every joint where the positions say.
  CHECK(max_abs_diff(recover_joints_from_rot(F), recover_joints(F)) <= 1e-9);
  DoubleArray q = inverse_kinematics(skel, P);
  CHECK(max_abs_diff(forward_kinematics(skel, q, root), P) <= 1e-12);
}

TEST_CASE("KIT encoding is mirror-equivariant with its symmetric skeleton", "[features][kit][mirror]") {
  const Skeleton& skel = Skeleton::kit();
  const DoubleArray P = synthetic_motion(skel, 60, 3);
  FeatureOptions opt;
  opt.skeleton = &skel;
  const DoubleArray a = extract_features(mirror_joints(P, skel), opt);
  const DoubleArray b = mirror_features(extract_features(P, opt), skel);
  CHECK(max_abs_diff(a, b) <= 1e-9);
}

TEST_CASE("extract_features options: no retarget and the foot threshold", "[features][golden]") {
  for (const auto& c : sample_clips::load_all()) {
    INFO("clip " << c.id);
    const DoubleArray J = to_double(c.joints);
    const DoubleArray with = extract_features(J);
    FeatureOptions opt;
    opt.uniform_skeleton = false;  // new_joints already have the target bone lengths
    const DoubleArray without = extract_features(J, opt);
    CHECK(max_diff(with, without, 0, with.dim(0), 0, 259) <= 1e-5);
    opt.feet_threshold = 0.0;  // strict less-than: nothing is below zero
    const DoubleArray none = extract_features(J, opt);
    opt.feet_threshold = 1e9;
    const DoubleArray all = extract_features(J, opt);
    for (int64_t t = 0; t < none.dim(0); ++t)
      for (int k = 259; k < 263; ++k) {
        CHECK(none.data[t * 263 + k] == 0.0);
        CHECK(all.data[t * 263 + k] == 1.0);
      }
  }
}

TEST_CASE("extract_features matches reference process_file on off-target synthetic motions",
          "[features][golden][kit]") {
  // tests/data/reference_process_file: outputs of HumanML3D's own uniform_skeleton +
  // process_file on FK motions whose bone lengths are off the target by up to 20 %.
  const std::string dir = bipo_test::source_dir() + "/tests/data/reference_process_file/";
  for (const Skeleton* skel : {&Skeleton::t2m(), &Skeleton::kit()}) {
    INFO("skeleton " << skel->name);
    const FloatArray joints = read_npy_f32(dir + skel->name + "_joints.npy");
    const FloatArray want = read_npy_f32(dir + skel->name + "_features.npy");
    FeatureOptions opt;
    opt.skeleton = skel;
    const FloatArray got = extract_features(joints, opt);
    REQUIRE(got.shape == want.shape);
    // Positions scale with the body: metres for t2m, millimetres for KIT.
    const double unit = skel->bone_lengths[skel->leg_idx1] + skel->bone_lengths[skel->leg_idx2];
    for (const auto& g : groups(skel->n_joints)) {
      const std::string n = g.name;
      const double err = max_diff(got, want, 0, got.dim(0), g.begin, g.end);
      INFO("group " << n << " max error " << err);
      if (n == "foot")
        CHECK(err == 0.0);
      else if (n == "rot_vel" || n == "rot6d")
        CHECK(err <= 1e-4);
      else
        CHECK(err <= 1e-5 * unit);
    }
  }
}

TEST_CASE("record_joints gives a joints record's joints and recovers unnormalized features",
          "[features][record]") {
  const Skeleton& skel = Skeleton::t2m();
  const DoubleArray P = synthetic_motion(skel, 40, 5);
  FloatArray joints(P.shape);
  for (size_t i = 0; i < P.data.size(); ++i) joints.data[i] = static_cast<float>(P.data[i]);
  const FloatArray feats = extract_features(joints);

  DoubleArray got;
  REQUIRE(record_joints(Record::joints("j", joints), got));
  REQUIRE(got.shape == joints.shape);
  double err = 0;
  for (size_t i = 0; i < got.data.size(); ++i) err = std::max(err, std::abs(got.data[i] - joints.data[i]));
  CHECK(err == 0.0);

  const FloatArray want = recover_joints(feats, skel);
  REQUIRE(record_joints(Record::features("f", feats), got));
  REQUIRE(got.shape == want.shape);
  err = 0;
  for (size_t i = 0; i < got.data.size(); ++i) err = std::max(err, std::abs(got.data[i] - want.data[i]));
  CHECK(err == 0.0);

  // Records that hold no positions leave the output alone.
  Record normalized = Record::features("n", feats);
  normalized.meta["normalized"] = true;
  DoubleArray untouched({1, 1});
  CHECK_FALSE(record_joints(normalized, untouched));
  CHECK_FALSE(record_joints(Record::tokens("t", Array<int32_t>({6, 4})), untouched));
  CHECK(untouched.shape == Shape{1, 1});

  // Wrong widths and non-finite values name the record.
  FloatArray narrow({10, 100});
  CHECK_THROWS_WITH(record_joints(Record::features("clip7", narrow), got),
                    Catch::Contains("record 'clip7'") && Catch::Contains("feature dim 100"));
  FloatArray bad = joints;
  bad.data[5] = std::nanf("");
  CHECK_THROWS_WITH(record_joints(Record::joints("clip8", bad), got),
                    Catch::Contains("record 'clip8'") && Catch::Contains("non-finite"));
  CHECK_THROWS_WITH(record_joints(Record::joints("clip8", bad), got, "--bones"),
                    Catch::StartsWith("--bones: ") && Catch::Contains("frame 0, joint 1"));
}

TEST_CASE("require_record_joints names what it needed and what it got", "[features][record]") {
  const DoubleArray P = synthetic_motion(Skeleton::t2m(), 20, 3);
  FloatArray joints(P.shape);
  for (size_t i = 0; i < P.data.size(); ++i) joints.data[i] = static_cast<float>(P.data[i]);
  CHECK(require_record_joints(Record::joints("j", joints)).shape == joints.shape);
  CHECK_THROWS_WITH(require_record_joints(Record::tokens("clip3", Array<int32_t>({6, 4}))),
                    "record 'clip3': expected joints or unnormalized features, got tokens");
  Record normalized = Record::features("clip4", extract_features(joints));
  normalized.meta["normalized"] = true;
  CHECK_THROWS_WITH(require_record_joints(normalized, "input"),
                    Catch::StartsWith("input: expected joints or unnormalized features, got features that are normalized"));
}

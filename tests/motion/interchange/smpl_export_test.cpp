#include "motion/interchange/smpl_export.h"

#include <catch2/catch.hpp>
#include <cmath>
#include <random>

#include "motion/core/error.h"
#include "motion/data/amass.h"
#include "motion/data/synthetic.h"
#include "motion/io/npy.h"
#include "motion/io/npz_write.h"
#include "motion/io/zip.h"
#include "sample_clips.h"
#include "test_body_model.h"
#include "test_data.h"

using namespace motion;

namespace {

const std::vector<int> kSmplhParents = {-1, 0,  0,  0,  1,  2,  3,  4,  5,  6,  7,  8,  9,
                                        9,  9,  12, 13, 14, 16, 17, 18, 19, 20, 22, 23, 20,
                                        25, 26, 20, 28, 29, 20, 31, 32, 20, 34, 35, 21, 37,
                                        38, 21, 40, 41, 21, 43, 44, 21, 46, 47, 21, 49, 50};

// Random SMPL-H parameters: body rotations up to ~1.2 rad about random axes, a drifting root.
void random_params(int64_t T, uint64_t seed, int pose_dim, DoubleArray* poses, DoubleArray* trans) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-0.7, 0.7);
  *poses = DoubleArray({T, pose_dim});
  *trans = DoubleArray({T, 3});
  for (int64_t t = 0; t < T; ++t) {
    for (int k = 0; k < 66; ++k) poses->data[t * pose_dim + k] = u(rng);
    for (int c = 0; c < 3; ++c) trans->data[t * 3 + c] = 0.1 * t * (c + 1) + u(rng);
  }
}

// A 52-joint SMPL-H-like body model in AMASS axes (Z up): the body is a synthetic standing pose,
// fingers 3 cm steps out of the wrists; shape component k moves joint j by 0.01 (k + 1) along
// axis (j + k) % 3. J_regressor averages two vertices per joint (vertex 2j at the joint plus
// d, vertex 2j + 1 minus d), so load_npz's regression is exercised.
BodyModel make_smplh(const std::string& path) {
  const DoubleArray frame =
      synth::generate_joints(synth::sample_clip(synth::Family::kClap, 1, 2.0));
  const int J = 52, V = 2 * J, B = 16;
  std::vector<double> joints(J * 3);
  for (int k = 0; k < 22; ++k) {
    const double X = frame.data[k * 3], Y = frame.data[k * 3 + 1], Z = frame.data[k * 3 + 2];
    joints[k * 3] = -X, joints[k * 3 + 1] = Z, joints[k * 3 + 2] = Y;
  }
  for (int j = 22; j < J; ++j) {
    const int p = kSmplhParents[j];
    const double side = j < 37 ? 1.0 : -1.0;
    for (int c = 0; c < 3; ++c) joints[j * 3 + c] = joints[p * 3 + c];
    joints[j * 3] += side * 0.03;
    joints[j * 3 + 2] -= 0.005 * ((j - 22) % 15 / 3);
  }
  DoubleArray vt({V, 3}), sd({V, 3, B}), jreg({J, V});
  IntArray kt({2, J});
  for (int j = 0; j < J; ++j) {
    for (int c = 0; c < 3; ++c) {
      const double d = 0.01 * (c + 1);
      vt.data[(2 * j) * 3 + c] = joints[j * 3 + c] + d;
      vt.data[(2 * j + 1) * 3 + c] = joints[j * 3 + c] - d;
    }
    for (int k = 0; k < B; ++k) {
      const int c = (j + k) % 3;
      sd.data[((2 * j) * 3 + c) * B + k] = 0.01 * (k + 1);
      sd.data[((2 * j + 1) * 3 + c) * B + k] = 0.01 * (k + 1);
    }
    jreg.data[j * V + 2 * j] = 0.5;
    jreg.data[j * V + 2 * j + 1] = 0.5;
    kt.data[j] = kSmplhParents[j] < 0 ? 4294967295LL : kSmplhParents[j];
    kt.data[J + j] = j;
  }
  NpzWriter w;
  w.add("J_regressor", jreg);
  w.add("v_template", vt);
  w.add("shapedirs", sd);
  w.add("kintree_table", kt);
  w.write(path);
  return BodyModel::load_npz(path);
}

// What motion-humanml3d does with an AMASS file (20 fps: stride 1), back in our axes.
DoubleArray read_back(const std::string& path, const BodyModel& bm, int pose_cols) {
  AmassSequence s = AmassSequence::load_npz(path);
  REQUIRE(s.poses.dim(1) == kSmplhPoseDim);
  if (pose_cols < kSmplhPoseDim) {  // a 22-joint model takes the body columns only
    DoubleArray p({s.poses.dim(0), pose_cols});
    for (int64_t t = 0; t < p.dim(0); ++t)
      for (int k = 0; k < pose_cols; ++k)
        p.data[t * pose_cols + k] = s.poses.data[t * kSmplhPoseDim + k];
    s.poses = p;
  }
  const DoubleArray pose_data = amass_to_pose(s, bm, bm);
  IndexRow row{"./pose_data/KIT/1/x_poses.npy", 0, pose_data.dim(0), "000000.npy"};
  const DoubleArray clip = segment_clip(pose_data, row);
  DoubleArray body({clip.dim(0), 22, 3});
  for (int64_t t = 0; t < clip.dim(0); ++t)
    for (int k = 0; k < 66; ++k) body.data[t * 66 + k] = clip.data[t * clip.dim(1) * 3 + k];
  return body;
}

double max_position_error(const DoubleArray& a, const DoubleArray& b) {
  REQUIRE(a.shape == b.shape);
  double e = 0;
  for (size_t i = 0; i < a.data.size(); ++i) e = std::max(e, std::abs(a.data[i] - b.data[i]));
  return e;
}

// Largest angle (degrees) between the bones parent -> j of a and b; `branch` selects the bones
// whose parent is the pelvis or spine3 (true) or the others (false).
double max_bone_angle_deg(const DoubleArray& a, const DoubleArray& b, bool branch) {
  const Skeleton& s = Skeleton::t2m();
  double worst = 0;
  for (int64_t t = 0; t < a.dim(0); ++t)
    for (int j = 1; j < 22; ++j) {
      const int p = s.parents[j];
      if ((p == 0 || p == 9) != branch) continue;
      Eigen::Vector3d u, v;
      for (int c = 0; c < 3; ++c) {
        u[c] = a.data[(t * 22 + j) * 3 + c] - a.data[(t * 22 + p) * 3 + c];
        v[c] = b.data[(t * 22 + j) * 3 + c] - b.data[(t * 22 + p) * 3 + c];
      }
      const double ang = std::atan2(u.cross(v).norm(), u.dot(v)) * 180.0 / M_PI;
      worst = std::max(worst, ang);
    }
  return worst;
}

}  // namespace

TEST_CASE("AMASS axes map is its own inverse and turns Y up into Z up", "[smpl_export]") {
  const DoubleArray p({1, 2, 3}, {1, 2, 3, -4, 5, 6});
  const DoubleArray a = swap_amass_axes(p);
  CHECK(a.data == std::vector<double>{-1, 3, 2, 4, 6, 5});
  CHECK(swap_amass_axes(a).data == p.data);
  CHECK_THROWS_WITH(swap_amass_axes(DoubleArray({2, 4})),
                    Catch::Contains("expected points [..., 3], got (2, 4)"));
}

TEST_CASE("skeleton body model is the t2m T-pose", "[smpl_export]") {
  const Skeleton& s = Skeleton::t2m();
  const BodyModel m = skeleton_body_model(s);
  REQUIRE(m.n_joints() == 22);
  CHECK(m.parents == s.parents);
  const DoubleArray r = m.rest_joints({});
  auto at = [&](int j) {
    return Eigen::Vector3d(r.data[j * 3], r.data[j * 3 + 1], r.data[j * 3 + 2]);
  };
  CHECK(at(0).norm() == 0.0);
  for (int j = 1; j < 22; ++j)
    CHECK((at(j) - at(s.parents[j])).norm() == Approx(s.bone_lengths[j]).margin(1e-12));
  // Left arm out along +x, right along -x, head above the pelvis.
  CHECK((at(20) - at(16)).normalized().x() == Approx(1.0));
  CHECK((at(21) - at(17)).normalized().x() == Approx(-1.0));
  CHECK(at(15).y() > 0.4);
  CHECK_THROWS_WITH(skeleton_body_model(Skeleton::kit()),
                    Catch::Contains("expected the 22-joint t2m skeleton") &&
                        Catch::Contains("got 'kit' (21 joints)"));
}

TEST_CASE("AMASS export round-trips our rest skeleton's joints through the AMASS reader",
          "[smpl_export][amass]") {
  bipo_test::ScopedTempDir dir("smpl_export_ours");
  const Skeleton& s = Skeleton::t2m();
  const BodyModel ours = skeleton_body_model(s);
  DoubleArray poses, trans;
  random_params(40, 7, 66, &poses, &trans);
  const DoubleArray joints = swap_amass_axes(ours.posed_joints(poses, trans, {}));  // our axes

  const SmplMotion m = solve_smpl(s, joints, 20.0, SmplExportOptions{});
  REQUIRE(m.poses.shape == Shape{40, 156});
  for (int64_t t = 0; t < 40; ++t)
    for (int k = 66; k < 156; ++k) REQUIRE(m.poses.data[t * 156 + k] == 0.0);
  write_amass_npz(dir / "clip.npz", m);

  const AmassSequence seq = AmassSequence::load_npz(dir / "clip.npz");
  CHECK(seq.fps == 20.0);
  CHECK(seq.gender == "neutral");
  CHECK(seq.betas == std::vector<double>(16, 0.0));
  const DoubleArray back = read_back(dir / "clip.npz", ours, 66);
  const double err = max_position_error(back, joints);
  INFO("largest joint position error " << err << " m");
  CHECK(err < 1e-4);
  CHECK(max_bone_angle_deg(back, joints, true) < 1e-3);
}

TEST_CASE("AMASS export with a body model round-trips bone directions", "[smpl_export][amass]") {
  bipo_test::ScopedTempDir dir("smpl_export_bm");
  const Skeleton& s = Skeleton::t2m();
  const BodyModel bm = make_smplh(dir / "model.npz");
  REQUIRE(bm.n_joints() == 52);
  const std::vector<double> betas = {0.5, -1.0, 0.25, 0, 0, 0, 0, 0, 0, 0.3};

  SECTION("a clip of the same body model: exact") {
    DoubleArray poses, trans;
    random_params(30, 11, 156, &poses, &trans);
    const DoubleArray posed = bm.posed_joints(poses, trans, betas);
    DoubleArray body({30, 22, 3});
    for (int64_t t = 0; t < 30; ++t)
      for (int k = 0; k < 66; ++k) body.data[t * 66 + k] = posed.data[t * 52 * 3 + k];
    const DoubleArray joints = swap_amass_axes(body);
    SmplExportOptions opt;
    opt.body_model = &bm;
    opt.betas = betas;
    opt.gender = "male";
    write_amass_npz(dir / "clip.npz", solve_smpl(s, joints, 20.0, opt));
    const AmassSequence seq = AmassSequence::load_npz(dir / "clip.npz");
    CHECK(seq.gender == "male");
    CHECK(seq.betas[1] == -1.0);
    CHECK(seq.betas[15] == 0.0);
    const DoubleArray back = read_back(dir / "clip.npz", bm, 156);
    INFO("positions " << max_position_error(back, joints) << " m, bones "
                      << max_bone_angle_deg(back, joints, false) << " deg, triads "
                      << max_bone_angle_deg(back, joints, true) << " deg");
    CHECK(max_bone_angle_deg(back, joints, false) < 1e-3);
    CHECK(max_bone_angle_deg(back, joints, true) < 1e-3);
    CHECK(max_position_error(back, joints) < 1e-4);
  }
  SECTION("the 22-joint model of the HumanML3D build test (Z-up rest): exact") {
    test_body_model::write_body_model(dir / "h3d/model.npz", test_body_model::rest_pose_amass());
    const BodyModel h3d = BodyModel::load_npz(dir / "h3d/model.npz");
    DoubleArray poses, trans;
    random_params(25, 5, 66, &poses, &trans);
    const DoubleArray joints = swap_amass_axes(h3d.posed_joints(poses, trans, {}));
    SmplExportOptions opt;
    opt.body_model = &h3d;
    write_amass_npz(dir / "h3d.npz", solve_smpl(s, joints, 20.0, opt));
    const DoubleArray back = read_back(dir / "h3d.npz", h3d, 66);
    CHECK(max_bone_angle_deg(back, joints, false) < 1e-3);
    CHECK(max_bone_angle_deg(back, joints, true) < 1e-3);
    CHECK(max_position_error(back, joints) < 1e-4);
  }
  SECTION("a synthetic walk (other proportions): every bone of a one-child joint exact") {
    const DoubleArray joints =
        synth::generate_joints(synth::sample_clip(synth::Family::kWalk, 3, 3.0));
    SmplExportOptions opt;
    opt.body_model = &bm;
    write_amass_npz(dir / "walk.npz", solve_smpl(s, joints, 20.0, opt));
    const DoubleArray back = read_back(dir / "walk.npz", bm, 156);
    const double other = max_bone_angle_deg(back, joints, false),
                 branch = max_bone_angle_deg(back, joints, true);
    INFO("bones of one-child joints " << other << " deg, pelvis/spine3 children " << branch
                                      << " deg");
    CHECK(other < 1.0);
    // The pelvis and spine3 triads are a best fit, between rest proportions that differ.
    CHECK(branch < 5.0);
  }
}

TEST_CASE("AMASS export of HumanML3D sample clips", "[smpl_export][amass][data]") {
  const std::vector<sample_clips::Clip> clips = sample_clips::load_all();
  REQUIRE(!clips.empty());
  bipo_test::ScopedTempDir tmp("smpl_export_samples");
  const Skeleton& s = Skeleton::t2m();
  const BodyModel ours = skeleton_body_model(s);
  const BodyModel bm = make_smplh(tmp / "model.npz");
  for (const auto& clip : clips) {
    const DoubleArray joints = sample_clips::to_double(clip.joints);
    write_amass_npz(tmp / "ours.npz", solve_smpl(s, joints, 20.0, SmplExportOptions{}));
    const DoubleArray back = read_back(tmp / "ours.npz", ours, 66);
    SmplExportOptions opt;
    opt.body_model = &bm;
    write_amass_npz(tmp / "bm.npz", solve_smpl(s, joints, 20.0, opt));
    const DoubleArray back_bm = read_back(tmp / "bm.npz", bm, 156);
    // HumanML3D's new_joints carry the t2m bone lengths but their subject's SMPL hip and collar
    // directions, so only the pelvis/spine3 triads (and the positions below them) are approximate.
    const double pos = max_position_error(back, joints);
    const double other = max_bone_angle_deg(back, joints, false),
                 branch = max_bone_angle_deg(back, joints, true);
    const double other_bm = max_bone_angle_deg(back_bm, joints, false);
    const double branch_bm = max_bone_angle_deg(back_bm, joints, true);
    INFO(clip.id << ": ours: positions " << pos << " m, bones " << other << " deg, triads "
                 << branch << " deg; body model: bones " << other_bm << " deg, triads " << branch_bm
                 << " deg");
    CHECK(other < 1e-3);
    CHECK(other_bm < 1e-3);
    // Measured: triads 3.8 to 5.8 deg, positions 1.4 to 1.7 cm.
    CHECK(branch < 10.0);
    CHECK(branch_bm < 10.0);
    CHECK(pos < 0.03);
  }
}

TEST_CASE("SMPL export options and inputs are checked", "[smpl_export]") {
  const Skeleton& s = Skeleton::t2m();
  const DoubleArray joints =
      synth::generate_joints(synth::sample_clip(synth::Family::kWalk, 3, 1.0));
  SmplExportOptions opt;
  opt.gender = "other";
  CHECK_THROWS_WITH(opt.validate(),
                    Catch::Contains("gender 'other' (expected male, female or neutral)"));
  opt = {};
  opt.betas.assign(17, 0.0);
  CHECK_THROWS_WITH(opt.validate(), Catch::Contains("expected at most 16 betas, got 17"));
  opt = {};
  opt.betas = {0.0, NAN};
  CHECK_THROWS_WITH(opt.validate(), Catch::Contains("beta 1 is nan"));
  opt = {};
  CHECK_THROWS_WITH(solve_smpl(s, DoubleArray({5, 21, 3}), 20.0, opt),
                    Catch::Contains("expected joints [T, 22, 3] with T >= 1, got (5, 21, 3)"));
  CHECK_THROWS_WITH(solve_smpl(s, joints, 0.0, opt),
                    Catch::Contains("frame rate 0 (expected > 0)"));
  CHECK_THROWS_WITH(solve_smpl(Skeleton::kit(), joints, 20.0, opt),
                    Catch::Contains("got 'kit' (21 joints)"));
  BodyModel bad = skeleton_body_model(s);
  bad.parents[13] = 12;
  opt.body_model = &bad;
  CHECK_THROWS_WITH(solve_smpl(s, joints, 20.0, opt),
                    Catch::Contains("body model joint 13 has parent 12, expected 9 (SMPL's tree)"));
  BodyModel small;
  small.parents = {-1, 0, 1};
  small.joint_template = DoubleArray({3, 3});
  opt.body_model = &small;
  CHECK_THROWS_WITH(solve_smpl(s, joints, 20.0, opt),
                    Catch::Contains("body model has 3 joints, expected at least 22"));
}

TEST_CASE("in-place export removes the horizontal root motion", "[smpl_export]") {
  const Skeleton& s = Skeleton::t2m();
  const DoubleArray joints =
      synth::generate_joints(synth::sample_clip(synth::Family::kWalk, 3, 2.0));
  SmplExportOptions opt;
  opt.in_place = true;
  const SmplMotion m = solve_smpl(s, joints, 20.0, opt);
  const int64_t T = joints.dim(0);
  for (int64_t t = 0; t < T; ++t) {
    // AMASS x = -our x, AMASS y = our z: both zero; AMASS z (up) = our root height.
    CHECK(m.trans.data[t * 3] == Approx(0.0).margin(1e-12));
    CHECK(m.trans.data[t * 3 + 1] == Approx(0.0).margin(1e-12));
    CHECK(m.trans.data[t * 3 + 2] == Approx(joints.data[t * 66 + 1]).margin(1e-12));
  }
}

TEST_CASE("SMPL params file holds the 24-joint pose, trans and 10 betas", "[smpl_export]") {
  bipo_test::ScopedTempDir dir("smpl_params");
  const Skeleton& s = Skeleton::t2m();
  const DoubleArray joints =
      synth::generate_joints(synth::sample_clip(synth::Family::kWalk, 3, 1.0));
  SmplExportOptions opt;
  opt.betas = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11};
  const SmplMotion m = solve_smpl(s, joints, 20.0, opt);
  write_smpl_params_npz(dir / "p.npz", m);
  const ZipReader zip = ZipReader::open(dir / "p.npz");
  REQUIRE(zip.entries().size() == 5);
  auto array = [&](const std::string& key) {
    const auto b = zip.read(key + ".npy");
    return parse_npy(b.data(), b.size(), key).to<double>();
  };
  const DoubleArray pose = array("pose");
  const int64_t T = joints.dim(0);
  REQUIRE(pose.shape == Shape{T, 72});
  for (int64_t t = 0; t < T; ++t)
    for (int k = 0; k < 72; ++k)
      REQUIRE(pose.data[t * 72 + k] == (k < 66 ? m.poses.data[t * 156 + k] : 0.0));
  CHECK(array("trans").data == m.trans.data);
  CHECK(array("betas").data == std::vector<double>{1, 2, 3, 4, 5, 6, 7, 8, 9, 10});
  CHECK(array("mocap_framerate").data == std::vector<double>{20.0});
  CHECK(zip.find("gender.npy") != nullptr);
  CHECK_THROWS_WITH(write_amass_npz(dir / "bad.npz", SmplMotion{}),
                    Catch::Contains("bad.npz': expected poses [T, 156]"));
}

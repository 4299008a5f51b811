#include "motion/interchange/bvh.h"

#include <catch2/catch.hpp>

#include <filesystem>

#include "motion/core/error.h"
#include "motion/io/npy.h"
#include "test_data.h"

using namespace motion;

namespace {

std::vector<std::string> sample_clips() {
  const auto dir = bipo_test::data_path("humanml3d-samples/new_joints");
  std::vector<std::string> out;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.path().extension() == ".npy") out.push_back(e.path().string());
  std::sort(out.begin(), out.end());
  return out;
}

double max_abs_diff(const DoubleArray& a, const DoubleArray& b) {
  REQUIRE(a.shape == b.shape);
  double m = 0;
  for (size_t i = 0; i < a.data.size(); ++i) m = std::max(m, std::abs(a.data[i] - b.data[i]));
  return m;
}

// Our joints from a BVH written by make_bvh (joint order = DFS order of the skeleton).
DoubleArray our_joints_from_bvh(const Bvh& bvh, const Skeleton& skel, double scale_to_m, bool z_up) {
  const DoubleArray all = bvh_positions(bvh);
  DoubleArray out({all.dim(0), skel.n_joints, 3});
  for (int j = 0; j < skel.n_joints; ++j) {
    const int b = bvh.find(skel.joint_names[j]);
    REQUIRE(b >= 0);
    for (int64_t t = 0; t < all.dim(0); ++t) {
      const double* p = all.ptr() + (t * all.dim(1) + b) * 3;
      double* q = out.ptr() + (t * skel.n_joints + j) * 3;
      q[0] = p[0] / scale_to_m;
      q[1] = (z_up ? p[2] : p[1]) / scale_to_m;
      q[2] = (z_up ? -p[1] : p[2]) / scale_to_m;
    }
  }
  return out;
}

}  // namespace

TEST_CASE("BVH export round trip reproduces the sample joints", "[bvh][golden]") {
  const auto& skel = Skeleton::t2m();
  for (const auto& path : sample_clips()) {
    INFO(path);
    const DoubleArray joints = read_npy_f64(path);
    for (auto rest : {RestPoseKind::kTPose, RestPoseKind::kFirstFrame}) {
      BvhExportOptions opt;
      opt.rest = rest;
      PoseTrack track;
      const Bvh bvh = make_bvh(skel, joints, 20.0, opt, &track);
      const Bvh back = parse_bvh(format_bvh(bvh), "round trip");
      CHECK(back.n_frames() == joints.dim(0));
      CHECK(back.frame_time == Approx(0.05));
      CHECK(max_abs_diff(our_joints_from_bvh(back, skel, 1.0, false), joints) < 1e-4);
      // No joint flips between frames. A flip is a ~180 degree jump; the fastest real motion in
      // the samples (the forearm in 012314's tennis serve) turns 66 degrees in one frame.
      CHECK(max_rotation_jump_deg(track) < 90.0);
    }
  }
}

TEST_CASE("BVH export in centimetres with Z up converts back to the same joints", "[bvh][golden]") {
  const auto& skel = Skeleton::t2m();
  const DoubleArray joints = read_npy_f64(sample_clips().front());
  BvhExportOptions opt;
  opt.units_scale = 100.0;
  opt.axis = UpAxis::kZUp;
  const Bvh back = parse_bvh(format_bvh(make_bvh(skel, joints, 20.0, opt)), "cm z-up");
  CHECK(max_abs_diff(our_joints_from_bvh(back, skel, 100.0, true), joints) < 1e-4);
}

TEST_CASE("BVH export in place removes the horizontal root motion", "[bvh][golden]") {
  const auto& skel = Skeleton::t2m();
  const DoubleArray joints = read_npy_f64(sample_clips().front());
  BvhExportOptions opt;
  opt.in_place = true;
  const Bvh bvh = make_bvh(skel, joints, 20.0, opt);
  const DoubleArray pos = bvh_positions(bvh);
  for (int64_t t = 0; t < pos.dim(0); ++t) {
    CHECK(std::abs(pos.data[static_cast<size_t>(t * pos.dim(1) * 3)]) < 1e-9);
    CHECK(std::abs(pos.data[static_cast<size_t>(t * pos.dim(1) * 3 + 2)]) < 1e-9);
  }
}

TEST_CASE("BVH import maps a Mixamo-style rig in cm with Z up at 40 fps", "[bvh][import][golden]") {
  const auto& skel = Skeleton::t2m();
  const DoubleArray joints = read_npy_f64(sample_clips().front());
  // The fixture: our exporter at 40 fps (every other frame is an original one), centimetres, Z up,
  // Mixamo names with a namespace, and extra finger joints that the importer must ignore.
  BvhExportOptions opt;
  opt.fps = 40.0;
  opt.units_scale = 100.0;
  opt.axis = UpAxis::kZUp;
  Bvh rig = make_bvh(skel, joints, 20.0, opt);
  const auto map = bvh_joint_map(skel, "mixamo");
  for (auto& j : rig.joints) j.name = "mixamorig:" + map.at(j.name);
  for (const char* hand : {"mixamorig:LeftHand", "mixamorig:RightHand"}) {
    const int h = rig.find(hand);
    REQUIRE(h >= 0);
    BvhJoint finger;
    finger.name = std::string(hand) + "Index1";
    finger.parent = h;
    finger.offset = rig.joints[h].end_offset;
    finger.has_end_site = true;
    finger.end_offset = finger.offset;
    finger.channel_start = rig.n_channels();
    rig.joints.push_back(finger);  // no channels: the motion data stays valid
  }
  BvhImportReport report;
  const Bvh parsed = parse_bvh(format_bvh(rig), "mixamo fixture");
  const DoubleArray back = import_bvh(parsed, skel, BvhImportOptions{}, &report);
  CHECK(report.preset == "hierarchy");
  CHECK(report.units == "cm");
  CHECK(report.axis == "z-up");
  CHECK(report.scale == Approx(0.01));
  CHECK(report.source_fps == Approx(40.0));
  CHECK(max_abs_diff(back, joints) < 1e-4);
  // The same by the names.
  BvhImportOptions by_name;
  by_name.preset = "mixamo";
  CHECK(max_abs_diff(import_bvh(parsed, skel, by_name, &report), joints) < 1e-4);
  CHECK(report.preset == "mixamo");
}

TEST_CASE("BVH import errors name the problem", "[bvh][import]") {
  const auto& skel = Skeleton::t2m();
  CHECK_THROWS_WITH(parse_bvh("HIERARCHY\nROOT Hips\n{\n OFFSET 0 0\n", "'x.bvh'"),
                    Catch::Contains("'x.bvh'") && Catch::Contains("line"));
  const std::string one =
      "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition Yposition Zposition\n"
      " End Site\n {\n  OFFSET 0 1 0\n }\n}\nMOTION\nFrames: 2\nFrame Time: 0.05\n0 0 0\n0 0\n";
  CHECK_THROWS_WITH(parse_bvh(one, "'t.bvh'"), Catch::Contains("truncated motion"));
  std::string ok = one.substr(0, one.size() - 4) + "0 0 0\n";
  const Bvh b = parse_bvh(ok, "'t.bvh'");
  CHECK_THROWS_WITH(import_bvh(b, skel, BvhImportOptions{}), Catch::Contains("'t.bvh': cannot find the body"));
  BvhImportOptions by_name;
  by_name.preset = "cmu";
  CHECK_THROWS_WITH(import_bvh(b, skel, by_name),
                    Catch::Contains("'t.bvh': joint map 'cmu' leaves 21 joint(s) unmatched") && Catch::Contains("left_knee (LeftLeg)"));
  CHECK_THROWS_WITH(bvh_joint_map(skel, "nonsense"), Catch::Contains("unknown joint-map preset 'nonsense'"));
}

TEST_CASE("resample_positions is exact on linear motion", "[bvh]") {
  DoubleArray a({5, 1, 3});
  for (int t = 0; t < 5; ++t)
    for (int k = 0; k < 3; ++k) a.data[static_cast<size_t>(t * 3 + k)] = 0.1 * t * (k + 1);
  const DoubleArray r = resample_positions(a, 20.0, 30.0);
  REQUIRE(r.dim(0) == 7);  // 0.2 s at 30 fps
  for (int t = 0; t < 7; ++t) CHECK(r.data[static_cast<size_t>(t * 3 + 2)] == Approx(0.3 * t * 20.0 / 30.0));
}

TEST_CASE("solve_pose keeps the twist continuous where the limb plane is undefined", "[bvh]") {
  const auto& skel = Skeleton::t2m();
  DoubleArray clip = read_npy_f64(sample_clips().front());
  // 60 frames of frame 0 with a straight right arm sweeping a cone, 6 degrees per frame.
  const int64_t nt = 60;
  DoubleArray j({nt, 22, 3});
  for (int64_t t = 0; t < nt; ++t) {
    std::copy(clip.ptr(), clip.ptr() + 66, j.ptr() + t * 66);
    const double a = t * 6.0 * M_PI / 180.0;
    const Eigen::Vector3d dir = Eigen::Vector3d(-std::cos(0.5), -std::sin(0.5) * std::cos(a), std::sin(0.5) * std::sin(a));
    double* p = j.ptr() + t * 66;
    Eigen::Vector3d sh(p[17 * 3], p[17 * 3 + 1], p[17 * 3 + 2]);
    const Eigen::Vector3d el = sh + dir * skel.bone_lengths[19], wr = el + dir * skel.bone_lengths[21];
    for (int k = 0; k < 3; ++k) {
      p[19 * 3 + k] = el[k];
      p[21 * 3 + k] = wr[k];
    }
  }
  PoseTrack track;
  const Bvh bvh = make_bvh(skel, j, 20.0, BvhExportOptions{}, &track);
  CHECK(max_rotation_jump_deg(track) < 12.0);
  CHECK(max_abs_diff(our_joints_from_bvh(bvh, skel, 1.0, false), j) < 1e-4);
}

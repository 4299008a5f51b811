#include "motion/data/amass.h"

#include <catch2/catch.hpp>

#include <cmath>
#include <fstream>

#include "motion/core/error.h"
#include "motion/io/file.h"
#include "motion/io/npy.h"
#include "test_data.h"
#include "test_zip.h"

using namespace motion;
using namespace test_zip;

namespace {

DoubleArray scalar(double v) { return DoubleArray(Shape{}, {v}); }

// A 3-joint chain body model: vertex v_k sits at (0, k, 0) + shape k * (0.1 * beta0, 0, 0);
// the joints regress exactly onto vertices 0, 2, 4 (V = 5, two rows blend two vertices).
std::string make_body_model(const std::string& dir, const std::string& name, double y_scale) {
  const int V = 5, J = 3, B = 16;
  DoubleArray vt({V, 3}), sd({V, 3, B}), jreg({J, V});
  for (int v = 0; v < V; ++v) {
    vt.data[v * 3 + 1] = y_scale * v / 2.0;  // y: 0, .5, 1, 1.5, 2 (times y_scale)
    sd.data[(v * 3 + 0) * B + 0] = 0.1 * v;  // beta0 moves vertex v by 0.1 v in x
    sd.data[(v * 3 + 2) * B + 12] = 5.0;     // beta12 is beyond the 10 kept components
  }
  jreg.data[0 * V + 0] = 1.0;
  jreg.data[1 * V + 1] = 0.5, jreg.data[1 * V + 3] = 0.5;  // joint 1 = mean of v1, v3 = v2
  jreg.data[2 * V + 4] = 1.0;
  IntArray kt({2, J}, {4294967295LL, 0, 1, 0, 1, 2});
  const std::string path = dir + "/" + name + ".npz";
  write_npz(path, {{"v_template", npy(vt)}, {"J_regressor", npy(jreg)}, {"shapedirs", npy(sd)},
                   {"kintree_table", npy(kt)}, {"bs_style", npy_unicode("lbs")}});
  return path;
}

void check_joint(const DoubleArray& j, int64_t t, int k, double x, double y, double z) {
  const int64_t J = j.dim(1);
  INFO("frame " << t << " joint " << k);
  CHECK(j.data[(t * J + k) * 3 + 0] == Approx(x).margin(1e-12));
  CHECK(j.data[(t * J + k) * 3 + 1] == Approx(y).margin(1e-12));
  CHECK(j.data[(t * J + k) * 3 + 2] == Approx(z).margin(1e-12));
}

}  // namespace

TEST_CASE("body model joints from regressor shape and kinematic tree", "[amass]") {
  const std::string dir = bipo_test::temp_dir("amass_body");
  const BodyModel m = BodyModel::load_npz(make_body_model(dir, "model", 1.0));
  REQUIRE(m.n_joints() == 3);
  CHECK(m.n_betas() == 10);
  CHECK(m.parents == std::vector<int>{-1, 0, 1});
  // Rest joints: J_regressor · (v_template + shapedirs · betas).
  const DoubleArray rest = m.rest_joints({2.0});
  CHECK(rest.data == std::vector<double>{0, 0, 0, 0.4, 1, 0, 0.8, 2, 0});
  // Extra betas beyond the kept 10 are ignored (beta12 would move z).
  std::vector<double> many(16, 0.0);
  many[12] = 1.0;
  CHECK(m.rest_joints(many).data == std::vector<double>{0, 0, 0, 0, 1, 0, 0, 2, 0});

  // Frame 0: root turned 90 degrees about +Z. Frame 1: joint 1 turned 90 degrees about +X.
  DoubleArray poses({2, 9}), trans({2, 3}, {1, 2, 3, 0, 0, 0});
  poses.data[2] = M_PI / 2;
  poses.data[9 + 3] = M_PI / 2;
  const DoubleArray j = m.posed_joints(poses, trans, {});
  REQUIRE(j.shape == Shape{2, 3, 3});
  check_joint(j, 0, 0, 1, 2, 3);
  check_joint(j, 0, 1, 1 - 1, 2 + 0, 3);  // (0, 1, 0) -> (-1, 0, 0)
  check_joint(j, 0, 2, 1 - 2, 2, 3);
  check_joint(j, 1, 1, 0, 1, 0);          // joint 1's own rotation moves only its children
  check_joint(j, 1, 2, 0, 1, 1);          // (0, 1, 0) about +X -> (0, 0, 1)
  // Fewer pose joints than model joints: the rest are unrotated.
  DoubleArray root_only({1, 3}, {0, M_PI, 0}), t0({1, 3});
  const DoubleArray jr = m.posed_joints(root_only, t0, {});
  check_joint(jr, 0, 2, 0, 2, 0);
  CHECK_THROWS_WITH(m.posed_joints(DoubleArray({1, 12}), t0, {}), Catch::Contains("K <= 3"));
  CHECK_THROWS_WITH(m.posed_joints(poses, t0, {}), Catch::Contains("expected trans (2, 3)"));
}

TEST_CASE("body model npz errors name the file and the array", "[amass]") {
  const std::string dir = bipo_test::temp_dir("amass_body_bad");
  write_npz(dir + "/bad.npz", {{"v_template", npy(DoubleArray({5, 3}))}});
  CHECK_THROWS_WITH(BodyModel::load_npz(dir + "/bad.npz"),
                    Catch::Contains("body model '" + dir + "/bad.npz'") && Catch::Contains("no array 'J_regressor'"));
  write_npz(dir + "/shape.npz", {{"v_template", npy(DoubleArray({5, 3}))}, {"J_regressor", npy(DoubleArray({3, 4}))},
                                 {"shapedirs", npy(DoubleArray({5, 3, 2}))}, {"kintree_table", npy(IntArray({2, 3}))}});
  CHECK_THROWS_WITH(BodyModel::load_npz(dir + "/shape.npz"), Catch::Contains("v_template: expected (4, 3), got (5, 3)"));
}

TEST_CASE("AMASS sequences are thinned posed and turned Y up", "[amass]") {
  const std::string dir = bipo_test::temp_dir("amass_seq");
  const BodyModel male = BodyModel::load_npz(make_body_model(dir, "male", 1.0));
  const BodyModel female = BodyModel::load_npz(make_body_model(dir, "female", 2.0));
  const int64_t T = 10;
  DoubleArray poses({T, 9}), trans({T, 3});
  for (int64_t t = 0; t < T; ++t) trans.data[t * 3 + 0] = 0.01 * t, trans.data[t * 3 + 2] = 0.1 * t;
  DoubleArray betas({16});
  betas.data[0] = 1.0;
  auto write_seq = [&](const std::string& name, const std::string& gender) {
    write_npz(dir + "/" + name, {{"poses", npy(poses)}, {"trans", npy(trans)}, {"betas", npy(betas)},
                                 {"gender", npy_unicode(gender)}, {"mocap_framerate", npy(scalar(60.0))}});
    return dir + "/" + name;
  };
  const AmassSequence s = AmassSequence::load_npz(write_seq("m_poses.npz", "male"));
  CHECK(s.fps == 60.0);
  CHECK(s.gender == "male");
  CHECK(s.betas.size() == 16);
  const DoubleArray j = amass_to_pose(s, male, female);
  REQUIRE(j.shape == Shape{4, 3, 3});  // frames 0, 3, 6, 9 (stride int(60 / 20))
  // Joint 2 at rest (0.4, 2, 0) (beta0 = 1) + trans of frame 9 (0.09, 0, 0.9); then (x, z, y).
  check_joint(j, 3, 2, 0.4 + 0.09, 0.9, 2.0);
  // Anything but "male" uses the female model, as the reference.
  const DoubleArray jn = amass_to_pose(AmassSequence::load_npz(write_seq("n_poses.npz", "neutral")), male, female);
  check_joint(jn, 0, 2, 0.4, 0.0, 4.0);
  // shape.npz (no frame rate) is not a motion.
  write_npz(dir + "/shape.npz", {{"betas", npy(betas)}, {"gender", npy_unicode("male")}});
  bool has_motion = true;
  AmassSequence::load_npz(dir + "/shape.npz", &has_motion);
  CHECK_FALSE(has_motion);
  CHECK_THROWS_WITH(AmassSequence::load_npz(dir + "/shape.npz"), Catch::Contains("not a motion file"));
}

TEST_CASE("HumanML3D downsampling stride", "[amass]") {
  CHECK(downsample_stride(120) == 6);
  CHECK(downsample_stride(100) == 5);
  CHECK(downsample_stride(59.94) == 2);  // int(), so not exactly 20 fps
  CHECK(downsample_stride(20) == 1);
  CHECK_THROWS_WITH(downsample_stride(10), Catch::Contains("below 20"));
}

TEST_CASE("index.csv rows crop trim and flip x as HumanML3D", "[amass]") {
  const std::string dir = bipo_test::temp_dir("amass_index");
  std::ofstream(dir + "/index.csv") << "source_path,start_frame,end_frame,new_name\n"
                                       "./pose_data/KIT/3/walk_poses.npy,2,5,000000.npy\n"
                                       "./pose_data/Eyes_Japan_Dataset/a/b_poses.npy,1,3,000001.npy\r\n"
                                       "./pose_data/humanact12/humanact12/P01.npy,0,-1,000002.npy\n";
  const auto rows = read_index_csv(dir + "/index.csv");
  REQUIRE(rows.size() == 3);
  CHECK(rows[1].source_path == "./pose_data/Eyes_Japan_Dataset/a/b_poses.npy");
  CHECK(rows[2].end_frame == -1);
  CHECK(rows[1].new_name == "000001.npy");
  CHECK(leading_trim_frames(rows[0].source_path) == 0);
  CHECK(leading_trim_frames(rows[1].source_path) == 60);
  CHECK(leading_trim_frames("./pose_data/MPI_HDM05/x.npy") == 60);
  CHECK(leading_trim_frames("./pose_data/TotalCapture/x.npy") == 20);
  CHECK(leading_trim_frames("./pose_data/MPI_Limits/x.npy") == 20);
  CHECK(leading_trim_frames("./pose_data/Transitions_mocap/x.npy") == 10);
  CHECK(is_humanact12(rows[2].source_path));

  // Pose data: x = frame index, y = joint, z = 1.
  const int64_t T = 70, J = 22;
  DoubleArray data({T, J, 3});
  for (int64_t t = 0; t < T; ++t)
    for (int64_t k = 0; k < J; ++k) data.data[(t * J + k) * 3] = t, data.data[(t * J + k) * 3 + 1] = k, data.data[(t * J + k) * 3 + 2] = 1;
  const DoubleArray a = segment_clip(data, rows[0]);
  REQUIRE(a.shape == Shape{3, J, 3});
  CHECK(a.data[0] == -2.0);                        // frame 2, x negated
  CHECK(a.data[(2 * J + 5) * 3] == -4.0);
  CHECK(a.data[(2 * J + 5) * 3 + 1] == 5.0);
  const DoubleArray b = segment_clip(data, rows[1]);  // frames 60 + [1, 3)
  REQUIRE(b.dim(0) == 2);
  CHECK(b.data[0] == -61.0);
  const DoubleArray c = segment_clip(data, rows[2]);  // HumanAct12: untouched
  CHECK(c.data == data.data);
  IndexRow past = rows[0];
  past.end_frame = 1000;  // Python slicing clamps
  CHECK(segment_clip(data, past).dim(0) == T - 2);
  past.start_frame = 500;
  CHECK_THROWS_WITH(segment_clip(data, past), Catch::Contains("segment '000000.npy'") && Catch::Contains("are empty"));

  std::ofstream(dir + "/bad.csv") << "source_path,start_frame,end_frame,new_name\n./a.npy,x,3,000000.npy\n";
  CHECK_THROWS_WITH(read_index_csv(dir + "/bad.csv"), Catch::Contains("line 2: bad frame numbers 'x', '3'"));
  std::ofstream(dir + "/short.csv") << "./a.npy,1,3\n";
  CHECK_THROWS_WITH(read_index_csv(dir + "/short.csv"), Catch::Contains("line 1: expected 4 fields"));
}

TEST_CASE("raw mirror swaps body and hand joints", "[amass][mirror]") {
  const int64_t J = 52;
  DoubleArray j({2, J, 3});
  for (int64_t t = 0; t < 2; ++t)
    for (int64_t k = 0; k < J; ++k) j.data[(t * J + k) * 3] = k + 100 * t, j.data[(t * J + k) * 3 + 1] = k;
  const DoubleArray m = mirror_raw_joints(j);
  auto x = [&](const DoubleArray& a, int64_t t, int k) { return a.data[(t * J + k) * 3]; };
  auto y = [&](const DoubleArray& a, int64_t t, int k) { return a.data[(t * J + k) * 3 + 1]; };
  CHECK(x(m, 0, 1) == -2.0);    // left hip slot holds the old right hip, x negated
  CHECK(y(m, 1, 21) == 20.0);   // right wrist <- left wrist
  CHECK(y(m, 0, 0) == 0.0);
  CHECK(x(m, 1, 15) == -115.0);
  CHECK(y(m, 0, 22) == 43.0);   // first left-hand joint <- first right-hand joint
  CHECK(y(m, 0, 34) == 46.0);
  CHECK(mirror_raw_joints(m).data == j.data);
  CHECK_THROWS_WITH(mirror_raw_joints(DoubleArray({1, 30, 3})), Catch::Contains("22, 24 or 52 joints, got 30"));
}

#include "motion/data/humanml3d_build.h"

#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "motion/data/amass.h"
#include "motion/core/error.h"
#include "motion/core/features.h"
#include "motion/io/file.h"
#include "motion/io/npy.h"
#include "motion/data/synthetic.h"
#include "test_data.h"
#include "test_body_model.h"
#include "test_zip.h"

using namespace motion;
using namespace test_zip;
using test_body_model::rest_pose_amass;
using test_body_model::write_body_model;
namespace fs = std::filesystem;

namespace {

// A 60 fps sequence: the root walks along AMASS +y (HumanML3D's +Z), the left knee bends.
void write_sequence(const std::string& path, int64_t T) {
  DoubleArray poses({T, 66}), trans({T, 3}), betas({16});
  for (int64_t t = 0; t < T; ++t) {
    poses.data[t * 66 + 4 * 3] = 0.4 * std::sin(t / 10.0) * std::sin(t / 10.0);  // knee about x
    poses.data[t * 66 + 2] = 0.002 * t;                                        // root about z (up)
    trans.data[t * 3 + 1] = 0.015 * t;
  }
  fs::create_directories(fs::path(path).parent_path());
  write_npz(path, {{"poses", npy(poses)}, {"trans", npy(trans)}, {"betas", npy(betas)},
                   {"gender", npy_unicode("female")}, {"mocap_framerate", npy(DoubleArray(Shape{}, {60.0}))}});
}

}  // namespace

TEST_CASE("HumanML3D recipe builds the dataset from AMASS files", "[amass][humanml3d]") {
  const std::string dl = bipo_test::temp_dir("h3d_downloads");
  const DoubleArray rest = rest_pose_amass();
  write_body_model(dl + "/smplh/male/model.npz", rest);
  write_body_model(dl + "/smplh/female/model.npz", rest);
  write_sequence(dl + "/amass/KIT/1/walk_poses.npz", 150);                // 50 frames at 20 fps
  write_sequence(dl + "/amass/Eyes_Japan_Dataset/a/b_poses.npz", 330);     // 110 frames, 60 trimmed
  // HumanAct12 ships Y-up joints already.
  fs::create_directories(dl + "/humanact12/humanact12");
  write_npy(dl + "/humanact12/humanact12/P01.npy",
            synth::generate_joints(synth::sample_clip(synth::Family::kWaveLeft, 2, 3.0)));
  std::ofstream(dl + "/index.csv") << "source_path,start_frame,end_frame,new_name\n"
                                      "./pose_data/KIT/1/walk_poses.npy,0,45,000000.npy\n"
                                      "./pose_data/Eyes_Japan_Dataset/a/b_poses.npy,5,45,000001.npy\n"
                                      "./pose_data/CMU/9/missing_poses.npy,0,40,000002.npy\n"
                                      "./pose_data/humanact12/humanact12/P01.npy,0,-1,000003.npy\n";
  write_zip(dl + "/texts.zip", {{"texts/000000.txt", {'a', '#', 'a', '/', 'D', 'E', 'T', '#', '0', '#', '0', '\n'}}});
  fs::create_directories(dl + "/splits");
  std::ofstream(dl + "/splits/train.txt") << "000000\nM000000\n";

  HumanML3DBuildOptions opt;
  opt.amass_dir = dl + "/amass";
  opt.smplh_dir = dl + "/smplh";
  opt.index_csv = dl + "/index.csv";
  opt.humanact12_dir = dl + "/humanact12";
  opt.texts = dl + "/texts.zip";
  opt.splits_dir = dl + "/splits";
  opt.out_dir = bipo_test::temp_dir("h3d_out");
  const HumanML3DBuildReport rep = build_humanml3d(opt);
  CHECK(rep.n_rows == 4);
  CHECK(rep.n_clips == 6);
  CHECK(rep.missing_sources == std::vector<std::string>{"./pose_data/CMU/9/missing_poses.npy"});
  CHECK(rep.failed.empty());

  // Raw clip 000000: frame 0 is the rest pose back in Y-up axes (poses and trans are 0 there).
  const DoubleArray raw0 = read_npy_f64(opt.out_dir + "/joints/000000.npy");
  REQUIRE(raw0.shape == Shape{45, 22, 3});
  const DoubleArray want0 = synth::generate_joints(synth::sample_clip(synth::Family::kClap, 1, 2.0));
  for (int k = 0; k < 66; ++k) CHECK(raw0.data[k] == Approx(want0.data[k]).margin(1e-9));
  // Frame 10 at 20 fps is raw frame 30: the root has moved 0.45 m forward (+Z).
  CHECK(raw0.data[10 * 66 + 2] - raw0.data[2] == Approx(0.45).margin(1e-9));
  // Eyes_Japan_Dataset: 3 s trimmed, then [5, 45): frame 0 is 20 fps frame 65 = raw frame 195.
  const DoubleArray raw1 = read_npy_f64(opt.out_dir + "/joints/000001.npy");
  REQUIRE(raw1.dim(0) == 40);
  CHECK(raw1.data[2] - raw0.data[2] == Approx(0.015 * 195).margin(1e-9));
  // The M copy is the raw mirror.
  CHECK(read_npy_f64(opt.out_dir + "/joints/M000001.npy").data == mirror_raw_joints(raw1).data);
  // HumanAct12: untouched.
  CHECK(read_npy_f64(opt.out_dir + "/joints/000003.npy").dim(0) == 61);

  // Features and recovered joints, as the feature pipeline makes them.
  for (const std::string id : {"000000", "M000000", "000001", "M000001", "000003", "M000003"}) {
    INFO(id);
    const FloatArray f = read_npy_f32(opt.out_dir + "/new_joint_vecs/" + id + ".npy");
    const DoubleArray raw = read_npy_f64(opt.out_dir + "/joints/" + id + ".npy");
    REQUIRE(f.shape == Shape{raw.dim(0) - 1, 263});
    const DoubleArray want = extract_features(raw);
    float err = 0;
    for (size_t i = 0; i < f.data.size(); ++i) err = std::max(err, std::abs(f.data[i] - static_cast<float>(want.data[i])));
    CHECK(err < 1e-6f);
    CHECK(read_npy_f32(opt.out_dir + "/new_joints/" + id + ".npy").shape == Shape{f.dim(0), 22, 3});
  }
  CHECK(read_npy_f32(opt.out_dir + "/Mean.npy").shape == Shape{263});
  CHECK(read_npy_f32(opt.out_dir + "/Std.npy").shape == Shape{263});
  CHECK(fs::exists(opt.out_dir + "/texts/000000.txt"));
  CHECK(fs::exists(opt.out_dir + "/train.txt"));
  // The posed sequences are cached.
  CHECK(fs::exists(opt.out_dir + "/pose_data/KIT/1/walk_poses.npy"));
}

TEST_CASE("HumanML3D recipe paths and options", "[amass][humanml3d]") {
  CHECK(amass_source_file("./pose_data/KIT/3/kick_high_left02_poses.npy", "/d/amass") ==
        "/d/amass/KIT/3/kick_high_left02_poses.npz");
  CHECK(humanact12_source_file("./pose_data/humanact12/humanact12/P11G01R02F1812T1847A0402.npy", "/d/h12") ==
        "/d/h12/humanact12/P11G01R02F1812T1847A0402.npy");
  HumanML3DBuildOptions o;
  CHECK_THROWS_WITH(o.validate(), Catch::Contains("amass_dir is empty"));
  o.amass_dir = "a", o.smplh_dir = "s", o.index_csv = "i", o.out_dir = "o", o.threads = 0;
  CHECK_THROWS_WITH(o.validate(), Catch::Contains("threads = 0"));
}

// Body model fixtures (SMPL-H model.npz files) that tests write for themselves.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "motion/core/array.h"
#include "motion/data/synthetic.h"
#include "test_zip.h"

namespace test_body_model {

// SMPL's kinematic tree for the 22 body joints.
inline const std::vector<int64_t>& body_parents() {
  static const std::vector<int64_t> p = {-1, 0, 0, 0, 1,  2,  3,  4,  5,  6,  7,
                                         8,  9, 9, 9, 12, 13, 14, 16, 17, 18, 19};
  return p;
}

// The rest joints [22, 3] of a 22-joint "SMPL-H": a synthetic standing pose in AMASS axes (Z up).
// HumanML3D's (x, y, z) -> (x, z, y) then x -> -x brings it back to Y up, facing +Z.
inline motion::DoubleArray rest_pose_amass() {
  namespace synth = motion::synth;
  const motion::DoubleArray j =
      synth::generate_joints(synth::sample_clip(synth::Family::kClap, 1, 2.0));
  motion::DoubleArray r({22, 3});
  for (int k = 0; k < 22; ++k) {
    const double X = j.data[k * 3], Y = j.data[k * 3 + 1], Z = j.data[k * 3 + 2];
    r.data[k * 3] = -X, r.data[k * 3 + 1] = Z, r.data[k * 3 + 2] = Y;
  }
  return r;
}

// Writes that model: J_regressor the identity over 22 vertices at `rest`, no shape blend shapes.
inline void write_body_model(const std::string& path, const motion::DoubleArray& rest) {
  using namespace test_zip;
  motion::DoubleArray jreg({22, 22}), sd({22, 3, 16});
  for (int k = 0; k < 22; ++k) jreg.data[k * 22 + k] = 1.0;
  const auto& parents = body_parents();
  motion::IntArray kt({2, 22});
  for (int k = 0; k < 22; ++k)
    kt.data[k] = parents[k] < 0 ? 4294967295LL : parents[k], kt.data[22 + k] = k;
  std::filesystem::create_directories(std::filesystem::path(path).parent_path());
  write_npz(path, {{"J_regressor", npy(jreg)},
                   {"v_template", npy(rest)},
                   {"shapedirs", npy(sd)},
                   {"kintree_table", npy(kt)}});
}

}  // namespace test_body_model

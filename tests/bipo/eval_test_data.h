// Shared by the evaluation and evaluator-training tests: a tiny dataset in the HumanML3D layout.
#pragma once

#include <fmt/format.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include "bipo/evaluator.h"
#include "motion/io/npy.h"
#include "test_data.h"

namespace {

constexpr int64_t kDim = 12;

// A tiny T2M evaluator with random (seeded) weights over `dim_pose`-wide features.
inline bipo::Evaluator tiny_evaluator(int64_t dim_pose = kDim) {
  bipo::EvaluatorConfig c;
  c.dim_pose = dim_pose;
  c.dim_word = 4;
  c.dim_text_hidden = 8;
  c.dim_coemb_hidden = 6;
  c.dim_movement_enc_hidden = 8;
  c.dim_movement_latent = 8;
  c.dim_motion_hidden = 10;
  torch::manual_seed(7);
  bipo::Evaluator ev(c);
  ev->eval();
  return ev;
}

inline std::string wv_dir() { return bipo_test::source_dir() + "/tests/data/word_vectors"; }

// A tiny dataset in the HumanML3D layout: n clips of 40..(40+2n) frames with 12-d features, two
// whole-clip captions each, plus a captioned sub-clip on every third clip, a clip that is too
// short, one that is too long and one without a texts/ file. `dim`: the feature width.
inline std::string write_dataset(const std::string& dir, int n,
                                 const std::string& split_name = "test", int64_t dim = kDim) {
  namespace fs = std::filesystem;
  fs::create_directories(dir + "/new_joint_vecs");
  fs::create_directories(dir + "/texts");
  std::ofstream split(dir + "/" + split_name + ".txt");
  const char* phrases[] = {"person/NOUN walk/VERB forward/ADV", "person/NOUN left/ADJ",
                           "walk/VERB", "zebra/NOUN walk/VERB left/ADV person/NOUN"};
  auto write_clip = [&](const std::string& id, int64_t frames, int salt) {
    motion::FloatArray f({frames, dim});
    for (int64_t t = 0; t < frames; ++t)
      for (int64_t k = 0; k < dim; ++k)
        f.data[t * dim + k] = static_cast<float>(std::sin(0.05 * t * (k + 1) + salt) + 0.1 * salt);
    motion::write_npy(dir + "/new_joint_vecs/" + id + ".npy", f);
    split << id << "\n";
  };
  for (int i = 0; i < n; ++i) {
    const std::string id = fmt::format("{:06d}", i);
    write_clip(id, 40 + 2 * i, i);
    std::ofstream t(dir + "/texts/" + id + ".txt");
    t << "caption a of " << id << "#" << phrases[i % 4] << "#0.0#0.0\n";
    t << "caption b of " << id << "#" << phrases[(i + 1) % 4] << "#nan#nan\n";
    if (i % 3 == 0 && 40 + 2 * i >= 50) t << "sub clip#" << phrases[2] << "#0.0#2.5\n";  // 50 frames
  }
  write_clip("short", 39, 1);
  std::ofstream(dir + "/texts/short.txt") << "too short#walk/VERB#0.0#0.0\n";
  write_clip("long", 200, 2);
  std::ofstream(dir + "/texts/long.txt") << "too long#walk/VERB#0.0#0.0\n";
  write_clip("notext", 60, 3);
  motion::write_npy(dir + "/Mean.npy", motion::FloatArray({dim}, std::vector<float>(dim, 0.1f)));
  motion::write_npy(dir + "/Std.npy", motion::FloatArray({dim}, std::vector<float>(dim, 2.0f)));
  return dir;
}

}  // namespace

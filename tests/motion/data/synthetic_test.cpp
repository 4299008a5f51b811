#include "motion/data/synthetic.h"

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "motion/core/error.h"
#include "motion/core/features.h"
#include "motion/data/h5pack.h"
#include "motion/io/file.h"
#include "motion/core/mirror.h"
#include "motion/io/npy.h"
#include "motion/core/skeleton.h"
#include "test_data.h"

using namespace motion;
using namespace motion::synth;

namespace {

struct V3 {
  double x, y, z;
};
V3 joint(const DoubleArray& j, int64_t t, int k) {
  const double* p = j.ptr() + (t * 22 + k) * 3;
  return {p[0], p[1], p[2]};
}
double dist(const V3& a, const V3& b) { return std::sqrt((a.x - b.x) * (a.x - b.x) + (a.y - b.y) * (a.y - b.y) + (a.z - b.z) * (a.z - b.z)); }

// Path length of joint k relative to the root.
double relative_path(const DoubleArray& j, int k) {
  double s = 0;
  for (int64_t t = 1; t < j.dim(0); ++t) {
    V3 a = joint(j, t - 1, k), ra = joint(j, t - 1, 0), b = joint(j, t, k), rb = joint(j, t, 0);
    s += dist({a.x - ra.x, a.y - ra.y, a.z - ra.z}, {b.x - rb.x, b.y - rb.y, b.z - rb.z});
  }
  return s;
}

// Body heading (rad) from hips and shoulders, as HumanML3D's facing direction.
double heading(const DoubleArray& j, int64_t t) {
  const V3 rh = joint(j, t, 2), lh = joint(j, t, 1), rs = joint(j, t, 17), ls = joint(j, t, 16);
  const double ax = (rh.x - lh.x) + (rs.x - ls.x), az = (rh.z - lh.z) + (rs.z - ls.z);
  // forward = up x across = (az, 0, -ax)
  return std::atan2(az, -ax);
}

// Total heading change, unwrapped frame by frame.
double heading_change(const DoubleArray& j) {
  double total = 0, prev = heading(j, 0);
  for (int64_t t = 1; t < j.dim(0); ++t) {
    double h = heading(j, t), d = h - prev;
    while (d > M_PI) d -= 2 * M_PI;
    while (d < -M_PI) d += 2 * M_PI;
    total += d;
    prev = h;
  }
  return total;
}

DoubleArray clip(Family f, uint64_t seed, double seconds = 0) {
  return generate_joints(sample_clip(f, seed, seconds));
}

std::string caption_key(const std::vector<Caption>& caps) {
  std::string s;
  for (const auto& c : caps) {
    s += c.text + "#";
    for (const auto& t : c.tokens) s += t + " ";
    s += "\n";
  }
  return s;
}

}  // namespace

TEST_CASE("synthetic family names round trip and mirror", "[synthetic]") {
  REQUIRE(all_families().size() == static_cast<size_t>(kNumFamilies));
  REQUIRE(kNumFamilies >= 24);
  for (Family f : all_families()) {
    CHECK(parse_family(family_name(f)) == f);
    CHECK(mirror_family(mirror_family(f)) == f);
  }
  CHECK(mirror_family(Family::kWaveLeft) == Family::kWaveRight);
  CHECK(mirror_family(Family::kCircleClockwise) == Family::kCircleCounterclockwise);
  CHECK(mirror_family(Family::kWalk) == Family::kWalk);
  CHECK_THROWS_WITH(parse_family("moonwalk"),
                    Catch::Contains("unknown family 'moonwalk'") && Catch::Contains("wave_left"));
}

TEST_CASE("synthetic clips are deterministic", "[synthetic]") {
  for (Family f : {Family::kWalk, Family::kCombo, Family::kJump, Family::kCircleClockwise}) {
    const ClipSpec a = sample_clip(f, 1234), b = sample_clip(f, 1234), c = sample_clip(f, 1235);
    const DoubleArray ja = generate_joints(a), jb = generate_joints(b), jc = generate_joints(c);
    REQUIRE(ja.shape == jb.shape);
    CHECK(std::memcmp(ja.ptr(), jb.ptr(), ja.data.size() * sizeof(double)) == 0);
    CHECK(caption_key(make_captions(a)) == caption_key(make_captions(b)));
    CHECK((ja.shape != jc.shape || ja.data != jc.data));
  }
}

TEST_CASE("every synthetic family gives valid joints and finite features", "[synthetic]") {
  const Skeleton& sk = Skeleton::t2m();
  for (Family f : all_families()) {
    for (uint64_t seed : {1, 2, 3}) {
      INFO(family_name(f) << " seed " << seed);
      const ClipSpec spec = sample_clip(f, seed);
      CHECK(spec.seconds() >= 2.0);
      CHECK(spec.seconds() <= 10.0 + 1e-9);
      const DoubleArray j = generate_joints(spec);
      REQUIRE(j.shape == Shape{spec.n_frames(), 22, 3});
      bool finite = true;
      double bone_err = 0, min_y = 1e9;
      for (int64_t t = 0; t < j.dim(0); ++t)
        for (int k = 0; k < 22; ++k) {
          const V3 p = joint(j, t, k);
          finite = finite && std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z);
          min_y = std::min(min_y, p.y);
          if (k > 0)
            bone_err = std::max(bone_err, std::abs(dist(p, joint(j, t, sk.parents[k])) - sk.bone_lengths[k]));
        }
      REQUIRE(finite);
      CHECK(bone_err < 1e-9);
      CHECK(min_y > 0.0);
      CHECK(min_y < 0.05);
      // Starts at the origin facing +Z.
      CHECK(std::abs(joint(j, 0, 0).x) < 0.03);
      CHECK(std::abs(joint(j, 0, 0).z) < 0.03);
      CHECK(std::abs(heading(j, 0)) < 0.1);
      const DoubleArray feats = extract_features(j);
      REQUIRE(feats.shape == Shape{j.dim(0) - 1, 263});
      CHECK(std::all_of(feats.data.begin(), feats.data.end(), [](double v) { return std::isfinite(v); }));
      const std::vector<Caption> caps = make_captions(spec);
      REQUIRE(caps.size() == 3);
      std::set<std::string> texts;
      for (const auto& c : caps) {
        texts.insert(c.text);
        CHECK(!c.tokens.empty());
      }
      CHECK(texts.size() == 3);
    }
  }
}

TEST_CASE("synthetic waving moves the named hand", "[synthetic]") {
  for (uint64_t seed : {1, 7, 9}) {
    const DoubleArray l = clip(Family::kWaveLeft, seed), r = clip(Family::kWaveRight, seed);
    CHECK(relative_path(l, 20) > 5 * relative_path(l, 21));
    CHECK(relative_path(r, 21) > 5 * relative_path(r, 20));
  }
  const DoubleArray raise = clip(Family::kRaiseLeftArm, 4);
  double max_up = -1;
  for (int64_t t = 0; t < raise.dim(0); ++t) max_up = std::max(max_up, joint(raise, t, 20).y - joint(raise, t, 16).y);
  CHECK(max_up > -0.1);  // the left wrist comes up to shoulder height or above
  CHECK(relative_path(raise, 20) > 5 * relative_path(raise, 21));
}

TEST_CASE("synthetic kicks and one-leg stands use the named leg", "[synthetic]") {
  for (uint64_t seed : {2, 5}) {
    const DoubleArray kl = clip(Family::kKickLeft, seed);
    double left_up = 0, right_up = 0;
    for (int64_t t = 0; t < kl.dim(0); ++t) {
      left_up = std::max(left_up, joint(kl, t, 10).y);
      right_up = std::max(right_up, joint(kl, t, 11).y);
    }
    CHECK(left_up > 0.3);
    CHECK(right_up < 0.05);
    // Standing on the left leg lifts the right foot.
    const DoubleArray sl = clip(Family::kStandLeftLeg, seed);
    left_up = right_up = 0;
    for (int64_t t = 0; t < sl.dim(0); ++t) {
      left_up = std::max(left_up, joint(sl, t, 10).y);
      right_up = std::max(right_up, joint(sl, t, 11).y);
    }
    CHECK(right_up > 0.2);
    CHECK(left_up < 0.05);
  }
}

TEST_CASE("synthetic locomotion goes the way its caption says", "[synthetic]") {
  for (uint64_t seed : {1, 2, 3}) {
    INFO("seed " << seed);
    auto end_root = [](const DoubleArray& j) { return joint(j, j.dim(0) - 1, 0); };
    const V3 w = end_root(clip(Family::kWalk, seed));
    CHECK(w.z > 1.5);
    const V3 jg = end_root(clip(Family::kJog, seed));
    CHECK(jg.z > 3.0);
    const V3 b = end_root(clip(Family::kWalkBackward, seed));
    CHECK(b.z < -0.8);
    CHECK(std::abs(b.x) < 0.3);
    const V3 sl = end_root(clip(Family::kSideStepLeft, seed));
    CHECK(sl.x > 0.4);  // +X is the person's left
    CHECK(std::abs(sl.z) < 0.2);
    const V3 sr = end_root(clip(Family::kSideStepRight, seed));
    CHECK(sr.x < -0.4);
    // Turning left increases the heading.
    const ClipSpec tl = sample_clip(Family::kTurnLeft, seed);
    const double dl = heading_change(generate_joints(tl));
    CHECK(dl == Approx(tl.actions[0].angle).margin(0.35));
    const ClipSpec tr = sample_clip(Family::kTurnRight, seed);
    CHECK(heading_change(generate_joints(tr)) == Approx(-tr.actions[0].angle).margin(0.35));
    // Counterclockwise seen from above (+Y) is turning left.
    CHECK(heading_change(clip(Family::kCircleCounterclockwise, seed)) > 3.0);
    CHECK(heading_change(clip(Family::kCircleClockwise, seed)) < -3.0);
  }
}

TEST_CASE("synthetic feet do not skate while on the ground", "[synthetic]") {
  const Family loco[] = {Family::kWalk, Family::kJog, Family::kWalkBackward, Family::kSideStepLeft,
                         Family::kTurnRight, Family::kCircleClockwise, Family::kStepOver, Family::kCombo};
  for (Family f : loco) {
    for (uint64_t seed : {11, 12}) {
      INFO(family_name(f) << " seed " << seed);
      const DoubleArray j = clip(f, seed);
      std::vector<double> slide;
      for (int64_t t = 1; t < j.dim(0); ++t)
        for (int k : {10, 11}) {
          const V3 a = joint(j, t - 1, k), b = joint(j, t, k);
          if (a.y < 0.035 && b.y < 0.035) slide.push_back(std::hypot(b.x - a.x, b.z - a.z));
        }
      REQUIRE(slide.size() > 20);
      std::sort(slide.begin(), slide.end());
      double mean = 0;
      for (double s : slide) mean += s;
      mean /= slide.size();
      CHECK(mean < 0.004);                                   // m per frame
      CHECK(slide[slide.size() * 95 / 100] < 0.015);
    }
  }
}

TEST_CASE("mirrored synthetic specs give mirrored captions", "[synthetic][mirror]") {
  for (Family f : all_families()) {
    for (uint64_t seed = 0; seed < 12; ++seed) {
      const ClipSpec spec = sample_clip(f, seed);
      const ClipSpec m = mirror_spec(spec);
      CHECK(m.family == mirror_family(spec.family));
      const auto caps = make_captions(spec), mcaps = make_captions(m);
      REQUIRE(caps.size() == mcaps.size());
      for (size_t c = 0; c < caps.size(); ++c) {
        INFO(family_name(f) << " seed " << seed << ": " << caps[c].text);
        CHECK(mirror_caption(caps[c].text) == mcaps[c].text);
        REQUIRE(caps[c].tokens.size() == mcaps[c].tokens.size());
        for (size_t k = 0; k < caps[c].tokens.size(); ++k)
          CHECK(mirror_caption(caps[c].tokens[k]) == mcaps[c].tokens[k]);
      }
      CHECK(caption_key(make_captions(mirror_spec(m))) == caption_key(caps));
    }
  }
  // Sides are in the words.
  const auto wl = make_captions(sample_clip(Family::kWaveLeft, 3));
  for (const auto& c : wl) {
    CHECK(c.text.find("left") != std::string::npos);
    CHECK(c.text.find("right") == std::string::npos);
  }
}

TEST_CASE("mirrored synthetic specs give mirrored motion", "[synthetic][mirror]") {
  // Equal up to the skeleton's own left/right bone length differences (a few cm).
  for (Family f : all_families()) {
    const ClipSpec spec = sample_clip(f, 21);
    const DoubleArray a = mirror_joints(generate_joints(spec));
    const DoubleArray b = generate_joints(mirror_spec(spec));
    REQUIRE(a.shape == b.shape);
    double err = 0;
    for (int64_t t = 0; t < a.dim(0); ++t)
      for (int k = 0; k < 22; ++k) err = std::max(err, dist(joint(a, t, k), joint(b, t, k)));
    INFO(family_name(f));
    CHECK(err < 0.08);
  }
}

TEST_CASE("synthetic captions carry word/POS tokens", "[synthetic]") {
  CHECK(pos_tokens("A man walks forward, then waves his left hand.") ==
        std::vector<std::string>{"a/DET", "man/NOUN", "walk/VERB", "forward/ADV", "then/ADV",
                                 "wave/VERB", "his/DET", "left/ADJ", "hand/NOUN"});
  CHECK(pos_tokens("someone turns left") ==
        std::vector<std::string>{"someone/PRON", "turn/VERB", "left/ADV"});
  CHECK(pos_tokens("a person does two squats to the right") ==
        std::vector<std::string>{"a/DET", "person/NOUN", "do/VERB", "two/NUM", "squat/NOUN",
                                 "to/ADP", "the/DET", "right/NOUN"});
  CHECK(pos_tokens("walks counter-clockwise")[1] == "counterclockwise/ADV");
  CHECK_THROWS_WITH(pos_tokens("a person moonwalks"),
                    Catch::Contains("word 'moonwalks'") && Catch::Contains("not in the lexicon"));
  // Every template of every family is covered by the lexicon (make_captions would throw).
  for (Family f : all_families())
    for (uint64_t seed = 0; seed < 40; ++seed) REQUIRE_NOTHROW(make_captions(sample_clip(f, seed)));
}

TEST_CASE("synthetic durations follow the request", "[synthetic]") {
  CHECK(sample_clip(Family::kWalk, 1, 4.0).n_frames() == 81);
  CHECK(sample_clip(Family::kWalk, 1, 1.0).seconds() == Approx(2.0));
  CHECK(sample_clip(Family::kJog, 1, 30.0).seconds() <= 10.0);
  // Repetitions are reduced to fit a short clip.
  const ClipSpec jj = sample_clip(Family::kJumpingJacks, 5, 3.0);
  CHECK(jj.seconds() <= 3.5);
}

TEST_CASE("synthetic action params validate each field", "[synthetic]") {
  ActionParams ok;
  REQUIRE_NOTHROW(ok.validate());
  auto expect = [](ActionParams a, const std::string& msg) {
    CHECK_THROWS_WITH(a.validate(), Catch::Contains(msg));
  };
  ActionParams a = ok;
  a.seconds = 12;
  expect(a, "seconds");
  a = ok, a.speed = 0;
  expect(a, "speed");
  a = ok, a.amplitude = 1.5;
  expect(a, "amplitude");
  a = ok, a.repetitions = 0;
  expect(a, "repetitions");
  a = ok, a.lead = 0;
  expect(a, "lead");
  a = ok, a.variant = 3;
  expect(a, "variant");
  a = ok, a.veer = 2;
  expect(a, "veer");
  a = ok, a.family = Family::kTurnLeft, a.angle = 0;
  expect(a, "angle");
  a = ok, a.family = Family::kCombo;
  expect(a, "combo");
}

TEST_CASE("synthetic dataset builds the HumanML3D layout deterministically", "[synthetic][dataset]") {
  namespace fs = std::filesystem;
  SynthOptions opt = SynthOptions::small();
  opt.n_clips = 30;
  opt.mirror = true;
  opt.seed = 5;
  opt.threads = 2;
  opt.out_dir = bipo_test::temp_dir("synthetic_a");
  const SynthReport rep = build_dataset(opt);
  CHECK(rep.n_clips == 60);
  auto lines = [](const std::string& path) {
    std::ifstream in(path);
    std::vector<std::string> out;
    for (std::string l; std::getline(in, l);) out.push_back(l);
    return out;
  };
  const auto train = lines(opt.out_dir + "/train.txt"), val = lines(opt.out_dir + "/val.txt"),
             test = lines(opt.out_dir + "/test.txt"), all = lines(opt.out_dir + "/all.txt"),
             train_val = lines(opt.out_dir + "/train_val.txt");
  CHECK(train.size() == 48);  // 80 % of 30 originals, with their M copies
  CHECK(val.size() == 4);
  CHECK(test.size() == 8);
  CHECK(all.size() == 60);
  CHECK(train_val.size() == 52);
  std::set<std::string> uniq(all.begin(), all.end());
  CHECK(uniq.size() == 60);
  for (const auto& id : train) CHECK(std::count(train.begin(), train.end(), id[0] == 'M' ? id.substr(1) : "M" + id) == 1);
  int64_t rows = 0;
  for (const auto& id : all) {
    INFO(id);
    const FloatArray f = read_npy_f32(opt.out_dir + "/new_joint_vecs/" + id + ".npy");
    const FloatArray j = read_npy_f32(opt.out_dir + "/new_joints/" + id + ".npy");
    REQUIRE(f.ndim() == 2);
    CHECK(f.dim(1) == 263);
    CHECK(j.shape == Shape{f.dim(0), 22, 3});
    CHECK(f.dim(0) >= 40);
    CHECK(f.dim(0) <= 200);
    rows += f.dim(0);
    const auto caps = lines(opt.out_dir + "/texts/" + id + ".txt");
    CHECK(caps.size() == 3);
  }
  CHECK(rows == rep.n_rows);
  // The M copy's captions are the mirrored captions.
  const auto t0 = lines(opt.out_dir + "/texts/000016.txt"), m0 = lines(opt.out_dir + "/texts/M000016.txt");
  REQUIRE(t0.size() == m0.size());
  for (size_t c = 0; c < t0.size(); ++c) CHECK(mirror_caption(t0[c]) == m0[c]);
  const FloatArray mean = read_npy_f32(opt.out_dir + "/Mean.npy"), std_ = read_npy_f32(opt.out_dir + "/Std.npy");
  CHECK(mean.shape == Shape{263});
  CHECK(std_.shape == Shape{263});
  CHECK(std::all_of(std_.data.begin(), std_.data.end(), [](float v) { return v > 0 && std::isfinite(v); }));

  // The HDF5 pack holds every clip with its split and captions.
  const DatasetPack pack = read_pack(opt.out_dir + "/synthetic.h5");
  CHECK(pack.n_clips() == 60);
  CHECK(pack.split_indices("train").size() == 48);
  CHECK(pack.offsets.back() == rep.n_rows);

  // Same options on one thread: the same bytes.
  SynthOptions one = opt;
  one.threads = 1;
  one.out_dir = bipo_test::temp_dir("synthetic_b");
  build_dataset(one);
  for (const std::string rel : {"Mean.npy", "Std.npy", "train.txt", "new_joint_vecs/000007.npy",
                                "new_joints/M000021.npy", "texts/000003.txt"})
    CHECK(read_file(opt.out_dir + "/" + rel) == read_file(one.out_dir + "/" + rel));
}

TEST_CASE("synthetic dataset options validate", "[synthetic][dataset]") {
  SynthOptions o;
  CHECK_THROWS_WITH(o.validate(), Catch::Contains("out_dir"));
  o.out_dir = "x";
  o.n_clips = 0;
  CHECK_THROWS_WITH(o.validate(), Catch::Contains("n_clips = 0"));
  o.n_clips = 10;
  o.threads = 0;
  CHECK_THROWS_WITH(o.validate(), Catch::Contains("threads = 0"));
  o.threads = 1;
  o.train_fraction = 0.9;
  o.val_fraction = 0.2;
  CHECK_THROWS_WITH(o.validate(), Catch::Contains("fraction"));
}

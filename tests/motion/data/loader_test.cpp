#include "motion/data/loader.h"

#include <catch2/catch.hpp>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>

#include "motion/data/dataset.h"
#include "motion/core/error.h"
#include "motion/data/h5pack.h"
#include "motion/io/file.h"
#include "motion/core/mirror.h"
#include "motion/io/npy.h"
#include "test_data.h"

using namespace motion;

namespace {

constexpr int kD = 263;

// A dataset whose feature dim 0 encodes (clip, row) = clip * 1000 + row, and dim d > 0 is
// clip + d / 1000, so any window can be traced back to its clip and start row.
struct ToyDataset {
  std::string root;
  std::vector<int64_t> lengths;
  std::vector<std::string> ids;
};

ToyDataset make_toy(const std::string& name, const std::vector<int64_t>& lengths,
                    bool with_segment = false) {
  ToyDataset t;
  t.root = bipo_test::temp_dir(name);
  t.lengths = lengths;
  std::filesystem::create_directories(t.root + "/new_joint_vecs");
  std::filesystem::create_directories(t.root + "/texts");
  std::string split;
  for (size_t c = 0; c < lengths.size(); ++c) {
    char id[16];
    std::snprintf(id, sizeof id, "%06zu", c);
    t.ids.push_back(id);
    FloatArray f({lengths[c], kD});
    for (int64_t r = 0; r < lengths[c]; ++r)
      for (int d = 0; d < kD; ++d)
        f.data[r * kD + d] = d == 0 ? static_cast<float>(c * 1000 + r) : static_cast<float>(c) + d / 1000.0f;
    write_npy(t.root + "/new_joint_vecs/" + id + ".npy", f);
    std::string txt = "a person turns left#a/DET person/NOUN turn/VERB left/ADV#0.0#0.0\n"
                      "clip " + std::to_string(c) + " second caption#clip/NOUN#0.0#0.0\n";
    if (with_segment) txt += "the first two seconds#first/ADJ#0.0#2.0\n";
    std::ofstream(t.root + "/texts/" + id + ".txt") << txt;
    split += std::string(id) + "\n";
  }
  std::ofstream(t.root + "/train.txt") << split;
  return t;
}

Normalizer identity_norm() {
  Normalizer n;
  n.mean = FloatArray({kD});
  n.std = FloatArray({kD});
  std::fill(n.std.data.begin(), n.std.data.end(), 1.0f);
  return n;
}

LoaderOptions options(const ToyDataset& t) {
  LoaderOptions o;
  o.source = t.root;
  o.batch_size = 2;
  o.normalizer = identity_norm();
  o.seed = 7;
  return o;
}

float at(const Batch& b, int64_t k, int64_t t, int d) {
  const int64_t T = b.features.dim(1);
  return b.features.data[(k * T + t) * kD + d];
}

}  // namespace

TEST_CASE("loader fixed windows are contiguous crops of long enough clips", "[loader]") {
  const ToyDataset toy = make_toy("loader_fixed", {30, 64, 100, 150, 210});
  LoaderOptions o = options(toy);
  Loader loader(o);
  CHECK(loader.n_clips() == 4);  // the 30-frame clip is shorter than the window
  CHECK(loader.n_skipped() == 1);
  CHECK(loader.batches_per_epoch() == 2);
  std::set<int> starts_seen;
  for (int step = 0; step < 40; ++step) {
    const Batch b = loader.next();
    REQUIRE(b.features.shape == Shape{2, 64, kD});
    for (int64_t k = 0; k < 2; ++k) {
      CHECK(b.lengths[k] == 64);
      const int clip = static_cast<int>(at(b, k, 0, 0)) / 1000;
      const int start = static_cast<int>(at(b, k, 0, 0)) % 1000;
      CHECK(b.names[k] == toy.ids[clip]);
      CHECK(clip != 0);
      CHECK(start + 64 <= toy.lengths[clip]);
      for (int64_t t = 0; t < 64; ++t) CHECK(at(b, k, t, 0) == clip * 1000 + start + t);
      CHECK(at(b, k, 10, 5) == Approx(clip + 0.005f));
      if (clip == 4) starts_seen.insert(start);
    }
  }
  CHECK(starts_seen.size() > 5);  // random starts
}

TEST_CASE("loader epochs visit every clip once", "[loader]") {
  const ToyDataset toy = make_toy("loader_epochs", {64, 70, 80, 90});
  LoaderOptions o = options(toy);
  Loader loader(o);
  for (int e = 0; e < 3; ++e) {
    std::multiset<std::string> seen;
    for (int s = 0; s < 2; ++s) {
      const Batch b = loader.next();
      CHECK(b.epoch == e);
      CHECK(loader.epoch() == e);
      seen.insert(b.names.begin(), b.names.end());
    }
    CHECK(seen == std::multiset<std::string>(toy.ids.begin(), toy.ids.end()));
  }
}

TEST_CASE("loader variable lengths follow the reference filter and rounding", "[loader]") {
  const ToyDataset toy = make_toy("loader_variable", {30, 39, 40, 41, 123, 199, 200, 260});
  LoaderOptions o = options(toy);
  o.mode = LoaderOptions::Mode::kVariable;
  Loader loader(o);
  CHECK(loader.n_clips() == 4);  // 40, 41, 123, 199: 40 <= N < 200
  std::map<int, std::set<int64_t>> lengths;
  for (int step = 0; step < 100; ++step) {
    const Batch b = loader.next();
    REQUIRE(b.features.shape == Shape{2, 196, kD});
    for (int64_t k = 0; k < 2; ++k) {
      const int64_t len = b.lengths[k];
      const int clip = static_cast<int>(at(b, k, 0, 0)) / 1000;
      const int start = static_cast<int>(at(b, k, 0, 0)) % 1000;
      const int64_t n = toy.lengths[clip];
      CHECK(len % 4 == 0);
      CHECK(len <= 196);
      CHECK((len == n / 4 * 4 || len == (n / 4 - 1) * 4));
      CHECK(start + len <= n);
      CHECK(at(b, k, len - 1, 0) == clip * 1000 + start + len - 1);
      for (int64_t t = len; t < 196; ++t) CHECK(at(b, k, t, 7) == 0.0f);  // zero padded
      lengths[clip].insert(len);
    }
  }
  CHECK(lengths[4] == std::set<int64_t>{116, 120});  // both roundings occur
  CHECK(lengths[5] == std::set<int64_t>{192, 196});
}

TEST_CASE("loader turns caption time spans into their own items", "[loader]") {
  const ToyDataset toy = make_toy("loader_segments", {60, 80, 120}, true);
  LoaderOptions o = options(toy);
  o.mode = LoaderOptions::Mode::kVariable;
  Loader loader(o);
  CHECK(loader.n_clips() == 3);
  CHECK(loader.n_items() == 6);  // each clip + its 40-row segment [0, 2 s)
  bool seen_segment = false;
  for (int s = 0; s < 30; ++s) {
    const Batch b = loader.next();
    for (int k = 0; k < 2; ++k)
      if (b.captions[k] == "the first two seconds") {
        seen_segment = true;
        CHECK(b.lengths[k] <= 40);
        CHECK(static_cast<int>(at(b, k, 0, 0)) % 1000 + b.lengths[k] <= 40);
      }
  }
  CHECK(seen_segment);
}

TEST_CASE("loader picks captions at random and mirrors at run time", "[loader][mirror]") {
  const ToyDataset toy = make_toy("loader_mirror", {64, 80, 100, 120});
  LoaderOptions o = options(toy);
  o.mirror = true;
  o.normalizer.mean.data[3] = 1.0f;
  o.normalizer.std.data[3] = 2.0f;
  Loader loader(o);
  int n_mirrored = 0, n_plain = 0;
  std::set<std::string> captions;
  for (int s = 0; s < 50; ++s) {
    const Batch b = loader.next();
    for (int k = 0; k < 2; ++k) {
      const bool m = b.names[k][0] == 'M';
      (m ? n_mirrored : n_plain)++;
      captions.insert(b.captions[k]);
      const int clip = std::stoi(b.names[k].substr(m ? 1 : 0));
      if (b.captions[k].find("turns") != std::string::npos) {
        CHECK(b.captions[k] == (m ? "a person turns right" : "a person turns left"));
        CHECK(b.tokens[k].back() == (m ? "right/ADV" : "left/ADV"));
      } else {
        CHECK(b.captions[k] == "clip " + std::to_string(clip) + " second caption");
      }
      // Features: normalize(mirror_features(raw window)) — dim 0 is negated by the mirror.
      const float v0 = at(b, k, 0, 0);
      const int start = static_cast<int>(m ? -v0 : v0) % 1000;
      FloatArray raw({64, kD});
      const FloatArray full = read_npy_f32(toy.root + "/new_joint_vecs/" + toy.ids[clip] + ".npy");
      std::memcpy(raw.ptr(), full.ptr() + start * kD, sizeof(float) * 64 * kD);
      const FloatArray want = o.normalizer.normalize(m ? mirror_features(raw) : raw);
      float err = 0;
      for (int64_t t = 0; t < 64; ++t)
        for (int d = 0; d < kD; ++d) err = std::max(err, std::abs(at(b, k, t, d) - want.data[t * kD + d]));
      CHECK(err < 1e-5f);
    }
  }
  CHECK(n_mirrored > 20);
  CHECK(n_plain > 20);
  CHECK(captions.size() >= 6);
}

TEST_CASE("loader batches are deterministic whatever the prefetch", "[loader]") {
  const ToyDataset toy = make_toy("loader_determinism", {64, 80, 100, 120, 150, 199});
  auto run = [&](uint64_t seed, int prefetch, LoaderOptions::Mode mode) {
    LoaderOptions o = options(toy);
    o.seed = seed;
    o.prefetch = prefetch;
    o.mode = mode;
    o.mirror = true;
    Loader loader(o);
    std::vector<Batch> out;
    for (int s = 0; s < 12; ++s) out.push_back(loader.next());
    return out;
  };
  for (auto mode : {LoaderOptions::Mode::kFixed, LoaderOptions::Mode::kVariable}) {
    const auto a = run(3, 0, mode), b = run(3, 4, mode), c = run(4, 2, mode);
    bool differs = false;
    for (size_t s = 0; s < a.size(); ++s) {
      CHECK(a[s].features.data == b[s].features.data);
      CHECK(a[s].names == b[s].names);
      CHECK(a[s].captions == b[s].captions);
      CHECK(a[s].lengths == b[s].lengths);
      differs = differs || a[s].features.data != c[s].features.data;
    }
    CHECK(differs);
  }
}

TEST_CASE("loader rejects bad options and sources", "[loader]") {
  const ToyDataset toy = make_toy("loader_errors", {64, 80});
  LoaderOptions ok = options(toy);
  REQUIRE_NOTHROW(ok.validate());
  auto expect = [](LoaderOptions o, const std::string& msg) {
    CHECK_THROWS_WITH(o.validate(), Catch::Contains(msg));
  };
  LoaderOptions o = ok;
  o.source = "";
  expect(o, "source is empty");
  o = ok, o.batch_size = 0;
  expect(o, "batch_size = 0");
  o = ok, o.window = 0;
  expect(o, "window = 0");
  o = ok, o.unit = 0;
  expect(o, "unit = 0");
  o = ok, o.prefetch = -1;
  expect(o, "prefetch = -1");
  o = ok, o.normalizer = Normalizer{};
  expect(o, "normalizer is empty");
  o = ok, o.mode = LoaderOptions::Mode::kVariable, o.min_frames = 4;
  expect(o, "min_frames = 4");
  o = ok, o.mode = LoaderOptions::Mode::kVariable, o.max_clip_frames = 300;
  expect(o, "max_clip_frames = 300");
  // Sources.
  o = ok, o.batch_size = 3;
  CHECK_THROWS_WITH(Loader(o), Catch::Contains("has 2 items after the length filter, fewer than batch_size 3"));
  o = ok, o.source = toy.root + "/nope";
  CHECK_THROWS(Loader(o));
  o = ok;
  o.normalizer.mean = FloatArray({251});
  o.normalizer.std = FloatArray({251});
  CHECK_THROWS_WITH(Loader(o), Catch::Contains("normalizer has 251 dims"));
  o = ok;
  o.normalizer.std.data[5] = 0.0f;
  CHECK_THROWS_WITH(Loader(o), Catch::Contains("std[5] = 0"));
}

TEST_CASE("loader reads an HDF5 pack like the folder it was packed from", "[loader][h5]") {
  const ToyDataset toy = make_toy("loader_pack", {64, 80, 100, 120, 150}, true);
  std::ofstream(toy.root + "/val.txt") << "";
  std::ofstream(toy.root + "/test.txt") << "";
  const std::string pack = toy.root + "/pack.h5";
  write_pack(Dataset(toy.root), pack, "all");
  for (auto mode : {LoaderOptions::Mode::kFixed, LoaderOptions::Mode::kVariable}) {
    LoaderOptions a = options(toy), b = options(toy);
    a.mode = b.mode = mode;
    a.mirror = b.mirror = true;
    b.source = pack;
    Loader la(a), lb(b);
    CHECK(la.n_items() == lb.n_items());
    for (int s = 0; s < 8; ++s) {
      const Batch x = la.next(), y = lb.next();
      CHECK(x.features.data == y.features.data);
      CHECK(x.names == y.names);
      CHECK(x.captions == y.captions);
    }
  }
}

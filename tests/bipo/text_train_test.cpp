#include "bipo_train/text_train.h"

#include <catch2/catch.hpp>
#include <cstdlib>
#include <optional>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "bipo/error.h"
#include "bipo/text_encoder.h"
#include "motion/data/synthetic.h"
#include "test_data.h"

using namespace bipo;

namespace {

// A toy dataset: 6 actions, each a distinct temporal pattern on 8 features, so that left vs
// right and walk vs jog differ the way the captions do.
std::vector<TextMotionPair> toy_pairs(int n_per_class, uint64_t seed) {
  const std::vector<std::string> captions = {
      "a person walks to the left",        "a person walks to the right",
      "a person jogs to the left",         "a person jogs to the right",
      "a person waves with the left hand", "a person raises the right hand"};
  torch::manual_seed(seed);
  std::vector<TextMotionPair> out;
  for (int k = 0; k < n_per_class; ++k) {
    for (size_t c = 0; c < captions.size(); ++c) {
      const int64_t t = 30 + (k * 7) % 20;
      const auto time = torch::linspace(0, 1, t).unsqueeze(1);  // [T, 1]
      auto m = 0.3 * torch::randn({t, 8});
      const double speed = (c == 2 || c == 3) ? 3.0 : 1.0;
      const double side = (c % 2 == 0) ? -1.0 : 1.0;
      if (c < 4) {
        m.slice(1, 0, 1) += side * speed * time;                  // root drift
        m.slice(1, 1, 2) += torch::sin(6.28 * speed * 2 * time);  // gait
      } else {
        m.slice(1, c == 4 ? 2 : 4, c == 4 ? 3 : 5) += torch::sin(12.0 * time) + 1.0;  // arm
      }
      out.push_back({"toy" + std::to_string(out.size()), captions[c], m});
    }
  }
  return out;
}

TextTrainOptions tiny_options() {
  TextTrainOptions o;
  o.epochs = 30;
  o.batch_size = 12;
  o.lr = 3e-3;
  o.temperature = 0.1;
  o.embed_dim = 16;
  o.hidden = 16;
  o.motion_hidden = 16;
  o.out_dim = 512;
  o.word_dropout = 0.05;
  o.seed = 3;
  return o;
}

}  // namespace

TEST_CASE("builtin text training separates left right walk jog on a toy set", "[text_train]") {
  torch::set_num_threads(1);
  const auto train = toy_pairs(4, 11);
  const auto held_out = toy_pairs(2, 12);
  const auto r = train_builtin_text(train, tiny_options());
  REQUIRE(r.epoch_loss.size() == 30);
  CHECK(r.epoch_loss.back() < r.epoch_loss.front());
  auto text = r.text;
  auto motion = r.motion;
  const auto s = text_retrieval(text, r.vocab, motion, held_out);
  WARN("toy retrieval top1 " << s.top1 << " top3 " << s.top3 << " chance " << s.chance_top1);
  CHECK(s.top1 > 3 * s.chance_top1);

  // Save, reload through make_text_encoder and get the same vectors; unknown words warn.
  const auto dir = bipo_test::temp_dir("builtin_text");
  auto result = r;
  save_text_train_result(dir + "/b.safetensors", result);
  auto enc = make_text_encoder("builtin:" + dir + "/b.safetensors");
  CHECK(enc->dim() == 512);
  CHECK(enc->name() == "builtin");
  const auto e = enc->encode({"a person walks to the left", "a person moonwalks to the left"});
  REQUIRE(e.sizes() == torch::IntArrayRef({2, 512}));
  CHECK(std::abs(e[0].norm().item<double>() - 1.0) < 1e-5);
  std::vector<std::vector<std::string>> w = {builtin_words("a person walks to the left")};
  auto [ids, lens] = builtin_batch(r.vocab, w, 40, nullptr);
  torch::NoGradGuard ng;
  CHECK(torch::allclose(e[0], text->forward(ids, lens)[0], 1e-5, 1e-6));
  const auto weights = load_builtin_text(dir + "/b.safetensors");
  auto m2 = load_motion_encoder(weights);
  auto t2 = weights.model;
  const auto s2 = text_retrieval(t2, weights.vocab, m2, held_out);
  CHECK(s2.top1 == Approx(s.top1));
}

TEST_CASE("builtin text training is deterministic and validates options", "[text_train]") {
  torch::set_num_threads(1);
  auto o = tiny_options();
  o.epochs = 2;
  const auto pairs = toy_pairs(2, 5);
  const auto a = train_builtin_text(pairs, o);
  const auto b = train_builtin_text(pairs, o);
  CHECK(a.epoch_loss == b.epoch_loss);
  o.batch_size = 1;
  CHECK_THROWS_WITH(train_builtin_text(pairs, o),
                    Catch::Contains("batch_size must be at least 2, got 1"));
  o = tiny_options();
  o.word_dropout = 1.0;
  CHECK_THROWS_WITH(o.validate(), Catch::Contains("word_dropout must be in [0, 1)"));
  CHECK_THROWS_WITH(train_builtin_text({}, tiny_options()), Catch::Contains("at least 2"));
}

// Held-out synthetic motions: $BIPO_SYNTH_DATASET's test split when set, else a fresh synthetic
// dataset drawn with another seed than the shipped weights' training data (seed 0), so that
// every motion and caption draw is new to the encoder.
TEST_CASE("shipped builtin encoder retrieves held-out synthetic motions", "[text_train][synth]") {
  const char* env = std::getenv("BIPO_SYNTH_DATASET");
  std::optional<bipo_test::ScopedTempDir> own;
  std::string root = env && *env ? env : "";
  if (root.empty()) {
    root = own.emplace("text_retrieval").path;
    motion::synth::SynthOptions so;
    so.out_dir = root;
    so.n_clips = 260;  // 10 of each family
    so.seed = 4242;
    so.train_fraction = 0.05;
    so.val_fraction = 0.05;
    so.write_h5 = false;
    motion::synth::build_dataset(so);
  }
  REQUIRE(std::filesystem::exists(root + "/texts"));
  const auto weights_path = default_builtin_text_path();
  if (!std::filesystem::exists(weights_path))
    bipo_test::skip("no builtin weights at " + weights_path);
  const auto w = load_builtin_text(weights_path);
  auto motion = load_motion_encoder(w);
  auto text = w.model;
  const auto pairs = load_text_motion_pairs(root, "test");
  REQUIRE(pairs.size() > 10);
  const auto s = text_retrieval(text, w.vocab, motion, pairs);
  WARN("synthetic test split: n " << s.n << " top1 " << s.top1 << " top3 " << s.top3 << " chance "
                                  << s.chance_top1);
  CHECK(s.top1 > 5 * s.chance_top1);

  // Action level: does a motion's best caption describe its family (left vs right, walk vs jog,
  // wave vs raise)? Families come from synthetic.json; an M<id> mirror swaps left and right.
  std::ifstream jf(root + "/synthetic.json");
  if (!jf) return;
  const auto fams = nlohmann::json::parse(jf)["families"];
  const auto family_of = [&](const std::string& id) -> std::string {
    const bool mirrored = !id.empty() && id[0] == 'M';
    const std::string base = mirrored ? id.substr(1) : id;
    if (!fams.contains(base)) return "";
    std::string f = fams[base].get<std::string>();
    if (!mirrored) return f;
    const auto swap = [&](const std::string& a, const std::string& b) {
      const auto p = f.find(a);
      if (p != std::string::npos) f = f.substr(0, p) + b + f.substr(p + a.size());
      return p != std::string::npos;
    };
    if (!swap("counterclockwise", "clockwise") && !swap("clockwise", "counterclockwise") &&
        !swap("left", "right"))
      swap("right", "left");
    return f;
  };
  std::vector<std::string> caps, cap_family;
  std::map<std::string, size_t> seen;
  for (const auto& p : pairs)
    if (seen.emplace(p.caption, caps.size()).second) {
      caps.push_back(p.caption);
      cap_family.push_back(family_of(p.id));
    }
  torch::NoGradGuard ng;
  std::vector<std::vector<std::string>> words;
  for (const auto& c : caps) words.push_back(builtin_words(c));
  auto [ids, lens] = builtin_batch(w.vocab, words, text->config().max_words, nullptr);
  const auto temb = text->forward(ids, lens);  // [C, 512]
  int64_t hits = 0, n = 0, lr_hits = 0, lr_n = 0;
  for (const auto& p : pairs) {
    const std::string f = family_of(p.id);
    if (f.empty()) continue;
    const auto m =
        motion->forward(p.motion.slice(0, 0, 196).unsqueeze(0),
                        torch::tensor({std::min<int64_t>(196, p.motion.size(0))}, torch::kLong));
    const auto best = m.matmul(temb.t()).argmax(-1).item<int64_t>();
    const bool hit = cap_family[static_cast<size_t>(best)] == f;
    hits += hit;
    ++n;
    if (f.find("left") != std::string::npos || f.find("right") != std::string::npos) {
      lr_hits += hit;
      ++lr_n;
    }
  }
  WARN("synthetic test split, family of the best caption: "
       << hits << " / " << n << " (" << static_cast<double>(hits) / std::max<int64_t>(n, 1)
       << "); left/right families " << lr_hits << " / " << lr_n);
  // Chance is about 1/26 families; the shipped weights give 0.93 and 258 / 258 left/right.
  CHECK(hits > n / 2);
  CHECK(lr_hits * 4 > lr_n * 3);
}

#include "bipo_train/evaluator_training.h"

#include <catch2/catch.hpp>

#include "bipo/error.h"
#include "eval_test_data.h"
#include "test_data.h"

using namespace bipo_train;
using Catch::Matchers::Contains;

namespace {

motion::Normalizer norm_of(const std::string& dir) {
  motion::Normalizer n;
  n.mean = motion::read_npy_f32(dir + "/Mean.npy");
  n.std = motion::read_npy_f32(dir + "/Std.npy");
  return n;
}

EvaluatorTrainOptions tiny_options(const std::string& dir) {
  EvaluatorTrainOptions o;
  o.data = dir;
  o.sizes.dim_word = 8;
  o.sizes.dim_text_hidden = 16;
  o.sizes.dim_coemb_hidden = 8;
  o.sizes.dim_movement_enc_hidden = 16;
  o.sizes.dim_movement_latent = 16;
  o.sizes.dim_motion_hidden = 16;
  o.set.batch_size = 8;
  o.decomp_batch = 16;
  o.decomp_iters = 60;
  o.match_iters = 60;
  o.log_every = 20;
  o.decomp_lr = 3e-3;
  o.lr = 3e-3;
  return o;
}

}  // namespace

TEST_CASE("contrastive loss matches the formula", "[evaluator_training]") {
  const auto a = torch::tensor({{0.0, 0.0}, {3.0, 4.0}});
  const auto b = torch::tensor({{3.0, 4.0}, {3.0, 4.0}});
  // pair 0: d = 5 (+eps), pair 1: d ~ 0.
  const double pos = contrastive_loss(a, b, torch::zeros({2}), 10.0).item<double>();
  CHECK(pos == Approx((25.0 + 0.0) / 2).epsilon(1e-5));
  const double neg = contrastive_loss(a, b, torch::ones({2}), 10.0).item<double>();
  CHECK(neg == Approx((25.0 + 100.0) / 2).epsilon(1e-4));
}

TEST_CASE("movement decoder inverts the encoder's shapes under T2M's names", "[evaluator_training]") {
  MovementConvDecoder dec(16, 8, 12);
  init_t2m_weights(*dec);
  CHECK(dec->forward(torch::randn({2, 6, 16})).sizes() == torch::IntArrayRef({2, 24, 12}));
  const auto names = dec->named_parameters().keys();
  CHECK(std::find(names.begin(), names.end(), "main.2.weight") != names.end());
  CHECK(dec->named_parameters()["main.0.bias"].abs().sum().item<double>() == 0.0);
}

TEST_CASE("evaluator training lowers both losses and saves learned word vectors", "[evaluator_training]") {
  const auto dir = write_dataset(bipo_test::temp_dir("eval_train") + "/data", 30, "train");
  auto opt = tiny_options(dir);
  std::vector<double> rec, match;
  opt.progress = [&](const std::string& l) {
    if (l.find("L1 ") != std::string::npos) rec.push_back(std::stod(l.substr(l.find("L1 ") + 3)));
    if (l.find(": loss ") != std::string::npos) match.push_back(std::stod(l.substr(l.find(": loss ") + 7)));
  };
  auto res = train_evaluator(opt, norm_of(dir));
  REQUIRE(rec.size() == 3);
  REQUIRE(match.size() == 3);
  CHECK(rec.back() < rec.front());
  CHECK(match.back() < match.front());
  CHECK(res.last_match_loss == Approx(match.back()).epsilon(1e-3));
  REQUIRE(res.word_vectors.defined());
  CHECK(res.vocab.size() == 8);  // sos eos unk + person walk forward left zebra
  CHECK(res.word_vectors.sizes() == torch::IntArrayRef({8, 8}));

  const auto path = bipo_test::temp_dir("eval_train_out") + "/ev.safetensors";
  bipo::save_evaluator(path, res.evaluator, res.word_vectors, res.vocab);
  auto back = bipo::load_evaluator(path);
  CHECK(back->config().dim_word == 8);
  const auto wv = bipo::read_evaluator_word_vectors(path);
  REQUIRE(wv.has_value());
  CHECK(wv->size() == 8);
  CHECK(wv->find("zebra")[0] == res.word_vectors[res.vocab.size() - 1][0].item<float>());
  // The official layout has no stored vectors.
  CHECK_FALSE(bipo::read_evaluator_word_vectors(
                  bipo_test::data_path("fixtures/t2m_evaluator/evaluator_tiny.safetensors"))
                  .has_value());
}

TEST_CASE("evaluator training options are validated", "[evaluator_training]") {
  EvaluatorTrainOptions o;
  CHECK_THROWS_WITH(o.validate(), Contains("no dataset folder"));
  o.data = "x";
  o.window = 30;
  CHECK_THROWS_WITH(o.validate(), Contains("window must be a multiple of 4 in [8, min_frames = 40], got 30"));
  o.window = 24;
  o.margin = 0;
  CHECK_THROWS_WITH(o.validate(), Contains("margin must be > 0"));
}

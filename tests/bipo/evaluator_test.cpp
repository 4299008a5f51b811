#include "bipo/evaluator.h"

#include <catch2/catch.hpp>

#include "bipo/error.h"
#include "bipo/state_dict.h"
#include "motion/io/npy.h"
#include "test_data.h"

using namespace bipo;
using Catch::Matchers::Contains;

namespace {

torch::Tensor npy(const std::string& name) {
  const auto path = bipo_test::data_path("fixtures/t2m_evaluator/" + name);
  const auto a = motion::read_npy(path);
  if (a.dtype == motion::DType::kI64) {
    const auto v = a.to<int64_t>();
    return torch::from_blob(const_cast<int64_t*>(v.ptr()), v.shape, torch::kInt64).clone();
  }
  const auto v = a.to<float>();
  return torch::from_blob(const_cast<float*>(v.ptr()), v.shape, torch::kFloat32).clone();
}

// The tiny evaluator's safetensors: its tensors and the sizes its __metadata__ states.
const NamedTensors& fixture_weights() {
  static const NamedTensors w =
      read_safetensors(bipo_test::data_path("fixtures/t2m_evaluator/evaluator_tiny.safetensors"));
  return w;
}
int64_t meta(const std::string& key) {
  const auto& md = fixture_weights().metadata;
  INFO("metadata key '" << key << "'");
  REQUIRE(md.count(key) == 1);
  return std::stoll(md.at(key));
}

double max_excess(const torch::Tensor& actual, const torch::Tensor& expected, double atol,
                  double rtol) {
  // max over elements of |a - e| - (atol + rtol |e|); <= 0 means allclose.
  return ((actual - expected).abs() - (atol + rtol * expected.abs())).max().item<double>();
}

double max_abs(const torch::Tensor& a, const torch::Tensor& b) {
  return (a - b).abs().max().item<double>();
}

}  // namespace

TEST_CASE("evaluator config is inferred from the tiny fixture weights", "[evaluator][golden]") {
  const auto sd = read_evaluator_weights(bipo_test::data_path("fixtures/t2m_evaluator/evaluator_tiny.safetensors"));
  CHECK(sd.size() == fixture_weights().tensors.size());
  const auto c = EvaluatorConfig::from_state_dict(sd);
  CHECK(c.dim_pose == meta("dim_pose"));
  CHECK(c.dim_word == meta("dim_word"));
  CHECK(c.dim_pos_ohot == meta("dim_pos_ohot"));
  CHECK(c.dim_movement_enc_hidden == meta("dim_movement_enc_hidden"));
  CHECK(c.dim_movement_latent == meta("dim_movement_latent"));
  CHECK(c.dim_text_hidden == meta("dim_text_hidden"));
  CHECK(c.dim_coemb_hidden == meta("dim_coemb_hidden"));
  CHECK(c.dim_motion_hidden == meta("dim_motion_hidden"));
}

TEST_CASE("evaluator modules match the reference embeddings", "[evaluator][golden]") {
  auto ev = load_evaluator(bipo_test::data_path("fixtures/t2m_evaluator/evaluator_tiny.safetensors"));
  const auto word = npy("word_embs.npy"), pos = npy("pos_ohot.npy"), sent = npy("sent_lens.npy");
  const auto motions = npy("motions.npy"), m_lens = npy("m_lens.npy");
  torch::NoGradGuard no_grad;

  // The movement encoder sees the features without the 4 foot contacts.
  const auto movements = ev->movement_encoder->forward(motions.narrow(2, 0, meta("dim_pose") - 4));
  const auto exp_mov = npy("movements.npy");
  REQUIRE(movements.sizes() == exp_mov.sizes());
  INFO("movements max abs " << max_abs(movements, exp_mov));
  CHECK(max_excess(movements, exp_mov, 1e-5, 1e-5) <= 0);

  const auto [text, motion] = ev->co_embeddings(word, pos, sent, motions, m_lens);
  const auto exp_text = npy("text_embedding.npy"), exp_motion = npy("motion_embedding.npy");
  REQUIRE(text.sizes() == exp_text.sizes());
  REQUIRE(motion.sizes() == exp_motion.sizes());
  INFO("text max abs " << max_abs(text, exp_text) << ", motion max abs " << max_abs(motion, exp_motion));
  CHECK(max_excess(text, exp_text, 1e-5, 1e-5) <= 0);
  CHECK(max_excess(motion, exp_motion, 1e-5, 1e-5) <= 0);

  // get_motion_embeddings: the batch reordered by align_idx = argsort(m_lens)[::-1].
  const auto align = npy("align_idx.npy");
  const auto sorted = ev->motion_embedding(motions.index_select(0, align), m_lens.index_select(0, align));
  CHECK(max_excess(sorted, npy("motion_embedding_sorted.npy"), 1e-5, 1e-5) <= 0);

  // One sample at a time gives the same embeddings (the packing keeps samples apart).
  for (int64_t i = 0; i < motions.size(0); ++i) {
    const auto one = ev->motion_embedding(motions.narrow(0, i, 1), m_lens.narrow(0, i, 1));
    CHECK(max_excess(one, exp_motion.narrow(0, i, 1), 1e-5, 1e-5) <= 0);
  }
}

TEST_CASE("evaluator reads the official finest.tar layout", "[evaluator][golden]") {
  const auto tar = bipo_test::data_path("fixtures/t2m_evaluator/evaluator_tiny_finest.tar");
  const StateDict from_tar = read_evaluator_weights(tar);
  const auto st = read_evaluator_weights(bipo_test::data_path("fixtures/t2m_evaluator/evaluator_tiny.safetensors"));
  REQUIRE(from_tar.size() == st.size());
  for (const auto& [k, v] : st) {
    INFO(k);
    REQUIRE(from_tar.count(k));
    CHECK(torch::equal(from_tar.at(k), v));
  }
  // The official layout loads directly and gives the reference embeddings.
  auto ev = load_evaluator(tar);
  const auto [text, motion] = ev->co_embeddings(npy("word_embs.npy"), npy("pos_ohot.npy"),
                                                npy("sent_lens.npy"), npy("motions.npy"),
                                                npy("m_lens.npy"));
  CHECK(max_excess(text, npy("text_embedding.npy"), 1e-5, 1e-5) <= 0);
  CHECK(max_excess(motion, npy("motion_embedding.npy"), 1e-5, 1e-5) <= 0);
}

TEST_CASE("evaluator save then load round trip", "[evaluator]") {
  EvaluatorConfig c;
  c.dim_pose = 12;
  c.dim_word = 8;
  c.dim_pos_ohot = 15;
  c.dim_text_hidden = 6;
  c.dim_coemb_hidden = 5;
  c.dim_movement_enc_hidden = 7;
  c.dim_movement_latent = 9;
  c.dim_motion_hidden = 10;
  torch::manual_seed(1);
  Evaluator ev(c);
  ev->eval();
  const auto dir = bipo_test::temp_dir("evaluator_rt");
  save_evaluator(dir + "/ev.safetensors", ev);
  auto back = load_evaluator(dir + "/ev.safetensors");
  CHECK(back->config().dim_motion_hidden == 10);
  const auto motions = torch::randn({3, 16, 12});
  const auto lens = torch::tensor({16, 8, 4}, torch::kInt64);
  CHECK(torch::allclose(ev->motion_embedding(motions, lens), back->motion_embedding(motions, lens)));
  const auto w = torch::randn({2, 5, 8}), p = torch::zeros({2, 5, 15});
  const auto sl = torch::tensor({3, 5}, torch::kInt64);  // ascending order is accepted too
  const auto t = ev->text_embedding(w, p, sl);
  CHECK(t.sizes() == torch::IntArrayRef({2, 5}));
  CHECK(torch::allclose(t, back->text_embedding(w, p, sl)));
}

TEST_CASE("evaluator rejects bad shapes lengths and configs", "[evaluator]") {
  EvaluatorConfig c;
  c.dim_pose = 3;
  CHECK_THROWS_WITH(c.validate(), Contains("dim_pose must be > 4, got 3"));
  c = EvaluatorConfig{};
  c.unit_length = 2;
  CHECK_THROWS_WITH(c.validate(), Contains("unit_length must be 4"));
  c = EvaluatorConfig{};
  c.dim_text_hidden = 0;
  CHECK_THROWS_WITH(c.validate(), Contains("dim_text_hidden must be > 0, got 0"));
  c = EvaluatorConfig{};
  c.max_motion_length = 198;
  CHECK_THROWS_WITH(c.validate(), Contains("max_motion_length must be a positive multiple of 4"));

  c = EvaluatorConfig{};
  c.dim_pose = 12;
  c.dim_word = 8;
  c.dim_text_hidden = c.dim_coemb_hidden = c.dim_movement_enc_hidden = c.dim_movement_latent =
      c.dim_motion_hidden = 4;
  Evaluator ev(c);
  CHECK_THROWS_WITH(ev->motion_embedding(torch::zeros({2, 16, 11}), torch::tensor({16, 8})),
                    Contains("expected motions [B, T, 12]") && Contains("got [2, 16, 11]"));
  CHECK_THROWS_WITH(ev->motion_embedding(torch::zeros({2, 16, 12}), torch::tensor({20, 8})),
                    Contains("length 20 of sample 0 is outside [1, 16]"));
  CHECK_THROWS_WITH(ev->motion_embedding(torch::zeros({2, 16, 12}), torch::tensor({16, 3})),
                    Contains("at least 4 frames"));
  CHECK_THROWS_WITH(ev->text_embedding(torch::zeros({2, 5, 8}), torch::zeros({2, 5, 14}), torch::tensor({5, 3})),
                    Contains("expected pos_ohot [2, 5, 15]"));
  CHECK_THROWS_WITH(load_evaluator("/nonexistent/ev.safetensors"),
                    Contains("loading evaluator '/nonexistent/ev.safetensors'"));
}

#include "bipo/clip_text.h"

#include <catch2/catch.hpp>

#include "bipo/error.h"
#include "bipo/state_dict.h"
#include "motion/io/npy.h"
#include "test_data.h"

using namespace bipo;

namespace {

torch::Tensor npy_f32(const std::string& rel) {
  const auto a = motion::read_npy_f32(bipo_test::data_path(rel));
  return torch::from_blob(const_cast<float*>(a.data.data()), a.shape, torch::kFloat).clone();
}

torch::Tensor fixture_tokens() {
  const auto a = motion::read_npy_i64(bipo_test::data_path("fixtures/clip_text_tower/tokens.npy"));
  return torch::from_blob(const_cast<int64_t*>(a.data.data()), a.shape, torch::kLong).clone();
}

// The tiny tower's sizes, as its safetensors __metadata__ states them.
int64_t meta(const std::string& key) {
  static const auto md =
      read_safetensors(bipo_test::data_path("fixtures/clip_text_tower/clip_text_tiny.safetensors"))
          .metadata;
  INFO("metadata key '" << key << "'");
  REQUIRE(md.count(key) == 1);
  return std::stoll(md.at(key));
}

double max_abs(const torch::Tensor& a, const torch::Tensor& b) {
  return (a - b).abs().max().item<double>();
}

}  // namespace

TEST_CASE("clip text config is inferred from the tiny state_dict as build_model does",
          "[clip_text][golden]") {
  const auto sd = clip_text_keys(
      load_state_dict(bipo_test::data_path("fixtures/clip_text_tower/clip_text_tiny.safetensors")));
  const auto c = ClipTextConfig::from_state_dict(sd);
  CHECK(c.width == meta("transformer_width"));
  CHECK(c.layers == meta("transformer_layers"));
  CHECK(c.heads == meta("transformer_heads"));
  CHECK(c.vocab_size == meta("vocab_size"));
  CHECK(c.context_length == meta("context_length"));
  CHECK(c.embed_dim == meta("embed_dim"));
  CHECK(sd.count("logit_scale") == 0);
}

TEST_CASE("clip text tower module matches encode_text and the intermediates",
          "[clip_text][golden]") {
  auto tower = load_clip_text_tower(
      bipo_test::data_path("fixtures/clip_text_tower/clip_text_tiny.safetensors"), torch::kCPU);
  const auto tokens = fixture_tokens();
  const auto want = npy_f32("fixtures/clip_text_tower/encode_text.npy");  // [B, embed_dim]
  std::vector<torch::Tensor> inter;
  torch::NoGradGuard ng;
  const auto got = tower->encode(tokens, &inter);
  REQUIRE(got.sizes() == want.sizes());
  const double err = max_abs(got, want);
  WARN("clip text module vs encode_text.npy: max abs " << err);
  CHECK(torch::allclose(got, want, 1e-4, 1e-4));
  const auto want_inter =
      npy_f32("fixtures/clip_text_tower/intermediates_rows01.npy");  // [S, R, ctx, width]
  // Stages: embeddings, one per resblock, ln_final; for the first R rows of the batch.
  const int64_t n_stages = want_inter.size(0), n_rows = want_inter.size(1);
  REQUIRE(n_stages == meta("transformer_layers") + 2);
  REQUIRE(inter.size() == static_cast<size_t>(n_stages));
  for (int64_t s = 0; s < n_stages; ++s) {
    INFO("stage " << s);
    const auto g = inter[static_cast<size_t>(s)].slice(0, 0, n_rows);
    CHECK(torch::allclose(g, want_inter[s], 1e-4, 1e-4));
    WARN("clip text intermediate " << s << ": max abs " << max_abs(g, want_inter[s]));
  }
}

TEST_CASE("clip torchscript archive encode_text matches the expected output",
          "[clip_text][golden]") {
  ClipScriptedText clip(bipo_test::data_path("fixtures/clip_text_tower/clip_text_tiny_jit.pt"),
                        torch::kCPU);
  CHECK(clip.vocab_size() == meta("vocab_size"));
  const auto want = npy_f32("fixtures/clip_text_tower/encode_text.npy");
  const auto got = clip.encode_tokens(fixture_tokens());
  REQUIRE(got.sizes() == want.sizes());
  WARN("clip torchscript vs encode_text.npy: max abs " << max_abs(got, want));
  CHECK(torch::allclose(got, want, 1e-5, 1e-5));
  // Another batch size than the traced one.
  REQUIRE(want.size(0) >= 3);
  const auto two = clip.encode_tokens(fixture_tokens().slice(0, 1, 3));
  CHECK(torch::allclose(two, want.slice(0, 1, 3), 1e-4, 1e-4));
}

TEST_CASE("clip text tower rejects bad input and bad state_dicts", "[clip_text]") {
  ClipTextConfig bad;
  bad.width = 100;
  bad.heads = 3;
  CHECK_THROWS_WITH(bad.validate(), Catch::Contains("width 100 is not divisible by heads 3"));
  bad = ClipTextConfig{};
  bad.layers = 0;
  CHECK_THROWS_WITH(bad.validate(), Catch::Contains("layers must be positive, got 0"));
  ClipTextConfig c;
  c.width = 64;
  c.layers = 1;
  c.heads = 1;
  c.vocab_size = 10;
  c.context_length = 5;
  c.embed_dim = 8;
  ClipTextTower tower(c);
  CHECK_THROWS_WITH(tower->forward(torch::zeros({2, 4}, torch::kLong)),
                    Catch::Contains("[B, 5]") && Catch::Contains("[2, 4]"));
  CHECK_THROWS_WITH(tower->forward(torch::full({1, 5}, 10, torch::kLong)),
                    Catch::Contains("[0, 10)"));
  auto sd = module_state(*tower);
  sd.erase("ln_final.weight");
  CHECK_THROWS_WITH(ClipTextConfig::from_state_dict(sd), Catch::Contains("'ln_final.weight'"));
  CHECK_THROWS_WITH(ClipScriptedText("/nonexistent/ViT-B-32.pt", torch::kCPU),
                    Catch::Contains("/nonexistent/ViT-B-32.pt"));
}

TEST_CASE("clip text tower in fp16 on cuda stays close to fp32", "[clip_text][cuda]") {
  if (!torch::cuda::is_available()) bipo_test::skip("no CUDA device");
  const auto path = bipo_test::data_path("fixtures/clip_text_tower/clip_text_tiny.safetensors");
  auto tower = load_clip_text_tower(path, torch::kCUDA);
  CHECK(tower->compute_dtype() == torch::kHalf);
  const auto want = npy_f32("fixtures/clip_text_tower/encode_text.npy");
  torch::NoGradGuard ng;
  const auto got = tower->forward(fixture_tokens()).to(torch::kFloat).cpu();
  ClipScriptedText jit(bipo_test::data_path("fixtures/clip_text_tower/clip_text_tiny_jit.pt"),
                       torch::kCUDA);
  const auto got_jit = jit.encode_tokens(fixture_tokens());
  WARN("cuda fp16 module vs fp32 reference: max abs "
       << max_abs(got, want) << "; cuda jit (fp32 weights) max abs " << max_abs(got_jit, want));
  CHECK(max_abs(got, want) < 5e-2);
  CHECK(torch::allclose(got_jit, want, 1e-3, 1e-3));
}

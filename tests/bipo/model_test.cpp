#include "bipo/model.h"

#include <catch2/catch.hpp>
#include <fmt/format.h>

#include <cstdlib>
#include <filesystem>

#include "bipo/error.h"
#include "test_data.h"

using namespace bipo;
namespace fs = std::filesystem;

namespace {

motion::Normalizer unit_norm() {
  motion::Normalizer n;
  n.mean = motion::FloatArray({263});
  n.std = motion::FloatArray({263}, std::vector<float>(263, 1.0f));
  return n;
}

Tokenizer tiny_tokenizer(uint64_t seed) {
  torch::manual_seed(seed);
  VQConfig c = VQConfig::uniform(4, 4, 8);
  c.depth = 1;
  return Tokenizer(c, unit_norm());
}

BipoTransformer tiny_transformer() {
  TransformerConfig c;
  c.embed_dim = 16;
  c.num_layers = 1;
  c.n_head = 2;
  c.block_size = 11;
  return BipoTransformer(c);
}

}  // namespace

TEST_CASE("load_model finds the tokenizer beside the model and checks the recorded hash", "[model]") {
  const bipo_test::ScopedTempDir dir("model_test_beside");
  const Tokenizer tok = tiny_tokenizer(1);
  tok.save(dir / "tokenizer.tok");
  auto t = tiny_transformer();
  save_transformer(dir / "bipo.safetensors", t, {{"tokenizer", tok.hash()}});
  const Model m = load_model(dir / "bipo.safetensors");
  REQUIRE(m.tokenizer);
  CHECK(m.tokenizer->hash() == tok.hash());
  CHECK(m.tokenizer_hash() == tok.hash());
  CHECK(m.text_encoder() == "builtin");

  save_transformer(dir / "other.safetensors", t, {{"tokenizer", "0123456789abcdef"}});
  CHECK_THROWS_WITH(load_model(dir / "other.safetensors"),
                    Catch::Contains("was trained on tokens of tokenizer 0123456789abcdef") &&
                        Catch::Contains(tok.hash()));
}

TEST_CASE("load_model without need_tokenizer leaves the tokenizer null when none is found", "[model]") {
  const bipo_test::ScopedTempDir dir("model_test_no_tokenizer");
  auto t = tiny_transformer();
  save_transformer(dir / "bipo.safetensors", t);
  const Model m = load_model(dir / "bipo.safetensors", "", false);
  CHECK_FALSE(m.tokenizer);
  CHECK_THROWS_WITH(load_model(dir / "bipo.safetensors"), Catch::Contains("no tokenizer found beside the model"));
  CHECK_THROWS_WITH(load_model(dir / "nope.safetensors"), Catch::Contains("no such model file"));
}

TEST_CASE("check_tokens refuses tokens of another tokenizer naming both hashes", "[model]") {
  const Tokenizer a = tiny_tokenizer(1), b = tiny_tokenizer(2);
  REQUIRE(a.hash() != b.hash());
  motion::Record src = motion::Record::features("clip", motion::FloatArray({8, 263}));
  const motion::Record from_a = a.token_record(src, motion::Array<int32_t>({6, 2}));
  const motion::Record from_b = b.token_record(src, motion::Array<int32_t>({6, 2}));

  Model with_tok;
  with_tok.tokenizer = std::make_shared<Tokenizer>(a);
  CHECK_NOTHROW(with_tok.check_tokens(from_a, "r0"));
  CHECK_THROWS_WITH(with_tok.check_tokens(from_b, "r1"),
                    Catch::StartsWith("r1: ") && Catch::Contains(a.hash()) && Catch::Contains(b.hash()));

  // Without a loaded tokenizer, the model's recorded hash decides.
  Model recorded;
  recorded.path = "m.safetensors";
  recorded.meta["tokenizer"] = a.hash();
  CHECK_NOTHROW(recorded.check_tokens(from_a, "r0"));
  CHECK_THROWS_WITH(recorded.check_tokens(from_b, "r1"),
                    Catch::Contains("made by tokenizer " + b.hash()) && Catch::Contains("trained on tokenizer " + a.hash()));
  motion::Record bare = motion::Record::tokens("bare", motion::Array<int32_t>({6, 2}));
  CHECK_THROWS_WITH(recorded.check_tokens(bare, "r2"), Catch::Contains("carry no tokenizer hash"));
  CHECK_THROWS_WITH(recorded.check_tokens(src, "r3"), Catch::Contains("expected a tokens record, got features"));
  Model unknown;  // an official checkpoint: no hash to check against
  CHECK_NOTHROW(unknown.check_tokens(bare, "r2"));
}

TEST_CASE("the model's text encoder is the recorded one unless overridden", "[model]") {
  Model clip;
  clip.path = "m.safetensors";
  clip.meta["text_encoder"] = "clip:ViT-B-32";
  CHECK(clip.text_encoder() == "clip:ViT-B-32");
  CHECK_THROWS_WITH(clip.make_text_encoder(""), Catch::Contains("give --text-encoder clip:PATH/ViT-B-32.pt"));

  Model builtin;
  builtin.path = "m.safetensors";
  builtin.meta["text_encoder"] = "builtin";
  builtin.meta["text_encoder_hash"] = "0000000000000000";
  if (!fs::exists(default_builtin_text_path())) return;  // no shipped weights in this tree
  CHECK_THROWS_WITH(builtin.make_text_encoder(""),
                    Catch::Contains("was trained with text encoder 'builtin' (0000000000000000)"));
  std::string mismatch;
  CHECK(builtin.make_text_encoder("builtin", "", "cpu", &mismatch)->dim() == 512);
  CHECK_THAT(mismatch, Catch::Contains("0000000000000000"));
  builtin.meta["text_encoder_hash"] = builtin.make_text_encoder("builtin")->hash();
  CHECK_NOTHROW(builtin.make_text_encoder(""));
}

TEST_CASE("default model paths follow BIPO_MODELS_DIR", "[model]") {
  setenv("BIPO_MODELS_DIR", "/somewhere/models", 1);
  CHECK(default_model_path() == "/somewhere/models/bipo.safetensors");
  CHECK(default_tokenizer_path() == "/somewhere/models/tokenizer.tok");
  CHECK_THROWS_WITH(load_model(""), Catch::Contains("no default model '/somewhere/models/bipo.safetensors'"));
  unsetenv("BIPO_MODELS_DIR");
}

TEST_CASE("default models folder without BIPO_MODELS_DIR is the source tree's here", "[model]") {
  // This test binary is not in the installed layout (<exe>/../share/bipo-motion/models), so the
  // models/ folder of the source tree it was built from is used (tests/install checks the
  // installed layout). An empty BIPO_MODELS_DIR counts as unset.
  const std::string src = bipo_test::source_dir() + "/models";
  if (!fs::is_directory(src)) bipo_test::skip("no models/ in this source tree");
  unsetenv("BIPO_MODELS_DIR");
  CHECK(default_models_dir() == src);
  CHECK(default_builtin_text_path() == src + "/builtin_text.safetensors");
  CHECK(default_evaluator_path() == src + "/evaluator.safetensors");
  setenv("BIPO_MODELS_DIR", "", 1);
  CHECK(default_models_dir() == src);
  unsetenv("BIPO_MODELS_DIR");
}

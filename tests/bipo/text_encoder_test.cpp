#include "bipo/text_encoder.h"

#include <catch2/catch.hpp>
#include <filesystem>

#include "bipo/builtin_text.h"
#include "bipo/clip_text.h"
#include "bipo/error.h"
#include "bipo/state_dict.h"
#include "bipo/text_cache.h"
#include "motion/text/clip_tokenizer.h"
#include "motion/io/file.h"
#include "test_data.h"

using namespace bipo;

namespace {

// A CLIP-shaped text tower with the real 49408-token vocabulary but a tiny width, saved as a
// state_dict: exercises the clip-state:PATH path end to end.
std::string tiny_clip_state(const std::string& dir) {
  torch::manual_seed(7);
  ClipTextConfig c;
  c.width = 64;
  c.layers = 1;
  c.heads = 1;
  c.embed_dim = 32;
  ClipTextTower tower(c);
  const auto path = dir + "/tiny_clip_text.safetensors";
  auto sd = module_state(*tower);
  sd["logit_scale"] =
      torch::tensor(4.6052f);  // present in CLIP's state_dict, unused by the text tower
  write_safetensors(path, sd);
  return path;
}

// Counts calls, to prove that the cache does not re-encode.
class CountingEncoder : public TextEncoder {
 public:
  torch::Tensor encode(const std::vector<std::string>& texts) override {
    calls += static_cast<int>(texts.size());
    auto out = torch::zeros({static_cast<int64_t>(texts.size()), 4});
    for (size_t i = 0; i < texts.size(); ++i)
      out[static_cast<int64_t>(i)].fill_(static_cast<double>(texts[i].size()));
    return out;
  }
  int dim() const override { return 4; }
  std::string hash() const override { return hash_; }
  std::string name() const override { return "counting"; }
  int calls = 0;
  std::string hash_ = "count-1";
};

}  // namespace

TEST_CASE("clip-state text encoder tokenizes and runs our tower", "[text_encoder][golden]") {
  const auto vocab = bipo_test::data_path("clip/bpe_simple_vocab_16e6.txt.gz");
  const auto dir = bipo_test::temp_dir("clip_state_encoder");
  const auto path = tiny_clip_state(dir);
  auto enc = make_text_encoder("clip-state:" + path, vocab, "cpu");
  CHECK(enc->dim() == 32);
  CHECK(enc->name() == "clip:tiny_clip_text");
  const std::vector<std::string> texts = {"a person walks forward", "a person jumps &amp; waves"};
  const auto got = enc->encode(texts);
  REQUIRE(got.sizes() == torch::IntArrayRef({2, 32}));
  // Same as tokenizing by hand and running the module.
  motion::ClipTokenizer tok(vocab);
  auto ids = tok.tokenize(texts);
  const auto tokens = torch::from_blob(ids.data(), {2, 77}, torch::kLong).clone();
  auto tower = load_clip_text_tower(path, torch::kCPU);
  torch::NoGradGuard ng;
  CHECK(torch::allclose(got, tower->forward(tokens), 1e-6, 1e-6));
  CHECK(enc->hash() == make_text_encoder("clip-state:" + path, vocab, "cpu")->hash());
}

TEST_CASE("make_text_encoder names the problem in its errors", "[text_encoder]") {
  CHECK_THROWS_WITH(make_text_encoder("bert:x"),
                    Catch::Contains("unknown text encoder kind 'bert'"));
  CHECK_THROWS_WITH(make_text_encoder("clip:"), Catch::Contains("clip needs a path"));
  CHECK_THROWS_WITH(make_text_encoder("clip:/nonexistent/ViT-B-32.pt"),
                    Catch::Contains("no such file '/nonexistent/ViT-B-32.pt'"));
  CHECK_THROWS_WITH(make_text_encoder("builtin:/nonexistent/b.safetensors"),
                    Catch::Contains("/nonexistent/b.safetensors"));
  CHECK_THROWS_WITH(parse_device("gpu7"), Catch::Contains("bad device 'gpu7'"));
  // The fixture archive has a 1000-token vocabulary: the CLIP tokenizer cannot feed it, and no
  // vocabulary sits beside it.
  const auto jit = bipo_test::data_path("fixtures/clip_text_tower/clip_text_tiny_jit.pt");
  CHECK_THROWS_WITH(make_text_encoder("clip:" + jit), Catch::Contains("--clip-vocab"));
  const auto vocab = bipo_test::data_path("clip/bpe_simple_vocab_16e6.txt.gz");
  const auto md =
      read_safetensors(bipo_test::data_path("fixtures/clip_text_tower/clip_text_tiny.safetensors"))
          .metadata;
  REQUIRE(md.count("vocab_size") == 1);
  CHECK_THROWS_WITH(make_text_encoder("clip:" + jit, vocab),
                    Catch::Contains(md.at("vocab_size") + "-token vocabulary"));
}

TEST_CASE("text cache encodes each caption once and round trips", "[text_cache]") {
  const auto dir = bipo_test::temp_dir("text_cache");
  CountingEncoder enc;
  const auto path = text_cache_path(dir, enc);
  CHECK(path == dir + "/text_cache_count-1.bin");
  size_t n_new = 0;
  const auto a = encode_cached(enc, {"walk", "run fast", "walk"}, path, 64, &n_new);
  CHECK(n_new == 2);
  CHECK(enc.calls == 2);
  CHECK(a[2][0].item<float>() == 4.0f);
  const auto b = encode_cached(enc, {"run fast", "walk", "jump"}, path, 64, &n_new);
  CHECK(n_new == 1);
  CHECK(enc.calls == 3);
  CHECK(torch::equal(b[0], a[1]));
  const auto c = TextCache::load(path);
  CHECK(c.size() == 3);
  CHECK(c.encoder_hash() == "count-1");
  REQUIRE(c.find("jump"));
  CHECK(c.find("jump")[0] == 4.0f);
  // Another encoder must not read this file.
  CountingEncoder other;
  other.hash_ = "count-2";
  CHECK_THROWS_WITH(encode_cached(other, {"walk"}, path),
                    Catch::Contains("belongs to encoder count-1, not count-2"));
  // Unknown versions and foreign files are refused.
  auto bytes = motion::read_file(path);
  bytes[8] = 9;
  motion::write_file_atomic(dir + "/v9.bin", bytes.data(), bytes.size());
  CHECK_THROWS_WITH(TextCache::load(dir + "/v9.bin"),
                    Catch::Contains("Unsupported text cache version 9."));
  bytes.resize(bytes.size() - 3);
  bytes[8] = 1;
  motion::write_file_atomic(dir + "/short.bin", bytes.data(), bytes.size());
  CHECK_THROWS_WITH(TextCache::load(dir + "/short.bin"), Catch::Contains("truncated"));
  motion::write_file_atomic(dir + "/junk.bin", "hello world!", 12);
  CHECK_THROWS_WITH(TextCache::load(dir + "/junk.bin"), Catch::Contains("not a text cache"));
}

TEST_CASE("builtin words and vocabulary", "[builtin_text]") {
  CHECK(builtin_words("A person WALKS, then turns left!") ==
        std::vector<std::string>{"a", "person", "walks", "then", "turns", "left"});
  CHECK(builtin_words("the person's arm") ==
        std::vector<std::string>{"the", "person", "'s", "arm"});
  const auto v = WordVocab::build({"walk left", "walk right", "jog"}, 1);
  CHECK(v.words[0] == "<pad>");
  CHECK(v.words[1] == "<unk>");
  CHECK(v.words[2] == "walk");
  CHECK(v.id("zebra") == WordVocab::kUnk);
  CHECK(WordVocab::from_lines(v.to_lines()).words == v.words);
  CHECK_THROWS_WITH(WordVocab::from_lines("a\nb\n"), Catch::Contains("<pad>"));
  BuiltinTextConfig bad;
  CHECK_THROWS_WITH(bad.validate(), Catch::Contains("vocab_size must be at least 2, got 0"));
  bad.vocab_size = 5;
  bad.hidden = 0;
  CHECK_THROWS_WITH(bad.validate(), Catch::Contains("hidden must be positive, got 0"));
}

TEST_CASE("text cache version 1 file still reads", "[text_cache][versioning]") {
  // Written by an independent writer from the layout in bipo/text_cache.h.
  const auto c = TextCache::load(bipo_test::source_dir() + "/tests/data/versioning/text_cache_v1.bin");
  CHECK(c.encoder_hash() == "demo-hash");
  CHECK(c.dim() == 3);
  CHECK(c.size() == 2);
  REQUIRE(c.find("a person walks"));
  CHECK(c.find("a person walks")[1] == -2.0f);
  REQUIRE(c.find(u8"caf\u00e9 \u2192"));
  CHECK(c.find(u8"caf\u00e9 \u2192")[1] == 3.25f);
  CHECK_FALSE(c.find("a person runs"));
}

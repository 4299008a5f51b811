#include "bipo/tokenizer.h"

#include <catch2/catch.hpp>
#include <fmt/format.h>
#include <fstream>

#include "bipo/convert.h"
#include "bipo/error.h"
#include "bipo/state_dict.h"
#include "motion/io/file.h"
#include "motion/io/npy.h"
#include "test_data.h"

using namespace bipo;

namespace {

const char* kParts[] = {"Root", "R_Leg", "L_Leg", "Backbone", "R_Arm", "L_Arm"};

motion::Normalizer unit_norm(int d = 263) {
  motion::Normalizer n;
  n.mean = motion::FloatArray({d});
  n.std = motion::FloatArray({d}, std::vector<float>(d, 1.0f));
  return n;
}

// A tiny tokenizer so tests stay fast.
VQConfig tiny_config() {
  VQConfig c = VQConfig::uniform(4, 4, 8);
  c.down_t = 2;
  c.depth = 1;
  return c;
}

motion::FloatArray random_features(int64_t T, uint64_t seed) {
  torch::manual_seed(seed);
  return to_float_array(torch::randn({T, 263}));
}

Tokenizer parity_tokenizer() {
  std::ifstream f(bipo_test::data_path("parity/config.json"));
  const auto cfg = VQConfig::from_json(nlohmann::json::parse(f).at("vq"));
  auto norm = motion::Normalizer::load(bipo_test::data_path("humanml3d-samples/Mean.npy"),
                                       bipo_test::data_path("humanml3d-samples/Std.npy"));
  return Tokenizer::from_official(bipo_test::data_path("parity/vq.pth"), cfg, norm);
}

torch::Tensor npy(const std::string& rel) {
  return to_tensor(motion::read_npy(bipo_test::data_path(rel)));
}

}  // namespace

TEST_CASE("tokenizer split and merge match whole2parts and parts2whole", "[tokenizer][golden]") {
  const Tokenizer tok = parity_tokenizer();
  const auto x = npy("parity/vq_input.npy").unsqueeze(0);
  const auto parts = tok.split(x);
  for (int p = 0; p < 6; ++p) {
    INFO(kParts[p]);
    CHECK(torch::equal(parts[p], npy(fmt::format("parity/vq_parts_in_{}.npy", kParts[p]))));
  }
  const auto merged = tok.merge(parts);
  CHECK((merged - npy("parity/vq_input_merged.npy").unsqueeze(0)).abs().max().item<float>() <= 1e-6f);
}

TEST_CASE("tokenizer on raw features gives the official indices and decode", "[tokenizer][golden]") {
  const Tokenizer tok = parity_tokenizer();
  const auto raw = motion::read_npy_f32(bipo_test::data_path("parity/vq_input_raw.npy"));
  const auto codes = tok.tokenize(raw);
  std::vector<torch::Tensor> expect;
  for (const char* p : kParts) expect.push_back(npy(fmt::format("parity/vq_idx_{}.npy", p))[0]);
  const auto expect_codes = torch::stack(expect).to(torch::kInt32);  // [n_parts, T / 4]
  REQUIRE(codes.shape == motion::Shape{expect_codes.size(0), expect_codes.size(1)});
  CHECK(torch::equal(to_tensor(codes), expect_codes));
  // decode(merge) then denormalize, against the official merged output denormalized the same way
  const auto feats = tok.detokenize(codes);
  REQUIRE(feats.shape == raw.shape);
  const auto want = tok.denormalize(npy("parity/vq_merged.npy")[0]);
  const double err = (to_tensor(feats) - want).abs().max().item<double>();
  const double scale = to_tensor(tok.normalizer().std).max().item<double>();
  CHECK(err <= 5e-6 * scale + 1e-6);
}

TEST_CASE("tokenizer save then load keeps hash tokens and config", "[tokenizer]") {
  const auto dir = bipo_test::temp_dir("tok_rt");
  torch::manual_seed(3);
  Tokenizer tok(tiny_config(), unit_norm());
  tok.train_info()["iterations"] = 7;
  const std::string h = tok.save(dir + "/a.tok");
  CHECK(h == tok.hash());
  CHECK(h.size() == 16);
  const Tokenizer back = Tokenizer::load(dir + "/a.tok");
  CHECK(back.hash() == h);
  CHECK(back.train_info()["iterations"] == 7);
  CHECK(back.config().to_json() == tok.config().to_json());
  const auto x = random_features(37, 1);
  const auto t1 = tok.tokenize(x), t2 = back.tokenize(x);
  CHECK(t1.shape == motion::Shape{6, 9});
  CHECK(t1.data == t2.data);
  const auto f = back.detokenize(t1);
  CHECK(f.shape == motion::Shape{36, 263});
  // decode(encode(decode(t))) is stable where the codes are well separated: at least the shapes
  // and finiteness hold; a different random model has a different hash.
  torch::manual_seed(4);
  Tokenizer other(tiny_config(), unit_norm());
  CHECK(other.hash() != h);
}

TEST_CASE("tokenizer batched tokenize equals one clip at a time", "[tokenizer]") {
  torch::manual_seed(5);
  Tokenizer tok(tiny_config(), unit_norm());
  std::vector<motion::FloatArray> clips = {random_features(40, 1), random_features(41, 2),
                                           random_features(16, 3), random_features(40, 4)};
  const auto batched = tok.tokenize(clips, 2);
  for (size_t i = 0; i < clips.size(); ++i) CHECK(batched[i].data == tok.tokenize(clips[i]).data);
  const auto dec = tok.detokenize(batched);
  // Decoding in a batch moves float rounding only (conv kernels depend on the batch size).
  for (size_t i = 0; i < clips.size(); ++i)
    CHECK((to_tensor(dec[i]) - to_tensor(tok.detokenize(batched[i]))).abs().max().item<float>() < 1e-5f);
}

TEST_CASE("tokenizer rejects bad inputs with clear messages", "[tokenizer]") {
  torch::manual_seed(6);
  Tokenizer tok(tiny_config(), unit_norm());
  CHECK_THROWS_WITH(tok.tokenize(motion::FloatArray({3, 263})),
                    Catch::Contains("expected features [T >= 4, 263], got (3, 263)"));
  CHECK_THROWS_WITH(tok.tokenize(motion::FloatArray({8, 262})), Catch::Contains("(8, 262)"));
  motion::Array<int32_t> t({6, 2});
  t.data[3] = 8;
  CHECK_THROWS_WITH(tok.detokenize(t), Catch::Contains("part 'R_Leg' token 1 = 8 is not a code (0..7)"));
  CHECK_THROWS_WITH(tok.detokenize(motion::Array<int32_t>({5, 2})), Catch::Contains("[6, L >= 1]"));
  CHECK_THROWS_WITH(Tokenizer(tiny_config(), unit_norm(100)), Catch::Contains("100"));
}

TEST_CASE("token records carry the tokenizer hash and others are refused", "[tokenizer]") {
  torch::manual_seed(7);
  Tokenizer a(tiny_config(), unit_norm());
  torch::manual_seed(8);
  Tokenizer b(tiny_config(), unit_norm());
  auto src = motion::Record::features("clip1", random_features(20, 9));
  src.captions = {"a person walks"};
  const auto r = a.token_record(src, a.tokenize(src.floats()));
  CHECK(r.kind == motion::RecordKind::kTokens);
  CHECK(r.meta["tokenizer"] == a.hash());
  CHECK(r.meta["n_frames"] == 20);
  CHECK(r.captions == src.captions);
  CHECK_NOTHROW(a.check_token_record(r, "record 0 ('clip1')"));
  CHECK_THROWS_WITH(b.check_token_record(r, "record 0 ('clip1')"),
                    Catch::Contains("record 0 ('clip1'): the tokens were made by tokenizer " + a.hash() +
                                    ", this model is " + b.hash()));
  auto no_hash = r;
  no_hash.meta.erase("tokenizer");
  CHECK_THROWS_WITH(a.check_token_record(no_hash, "x"), Catch::Contains("no tokenizer hash"));
  CHECK_THROWS_WITH(a.check_token_record(src, "x"), Catch::Contains("expected a tokens record"));
}

TEST_CASE("tokenizer files: unknown version, wrong format and edited contents", "[tokenizer]") {
  const auto dir = bipo_test::temp_dir("tok_bad");
  torch::manual_seed(9);
  Tokenizer tok(tiny_config(), unit_norm());
  tok.save(dir + "/a.tok");
  auto nt = read_safetensors(dir + "/a.tok");
  auto meta = nt.metadata;
  meta["version"] = "2";
  write_safetensors(dir + "/v2.tok", nt.tensors, meta);
  CHECK_THROWS_WITH(Tokenizer::load(dir + "/v2.tok"),
                    Catch::Contains("v2.tok': Unsupported tokenizer version 2."));
  meta = nt.metadata;
  meta["format"] = "pt";
  write_safetensors(dir + "/pt.tok", nt.tensors, meta);
  CHECK_THROWS_WITH(Tokenizer::load(dir + "/pt.tok"), Catch::Contains("not a bipo tokenizer"));
  auto edited = nt.tensors;
  edited["vqvae.dec_Root.model.0.bias"] = edited["vqvae.dec_Root.model.0.bias"] + 1.0f;
  write_safetensors(dir + "/edit.tok", edited, nt.metadata);
  CHECK_THROWS_WITH(Tokenizer::load(dir + "/edit.tok"), Catch::Contains("content hash mismatch"));
  CHECK_THROWS_WITH(Tokenizer::load(dir + "/missing.tok"), Catch::Contains("missing.tok"));
}

TEST_CASE("tokenizer version 1 file still loads", "[tokenizer][versioning]") {
  const auto path = bipo_test::source_dir() + "/tests/data/versioning/tokenizer_v1.safetensors";
  const Tokenizer tok = Tokenizer::load(path);
  CHECK(tok.hash() == "600b3856180385bb");
  CHECK(tok.config().n_parts() == 6);
  const auto codes = tok.tokenize(random_features(16, 11));
  CHECK(codes.shape == motion::Shape{6, 4});
}

// Run by hand (bipo_tests "[.generate]") to write the versioning file of the current version.
TEST_CASE("generate tokenizer versioning file", "[.generate]") {
  torch::manual_seed(1);
  Tokenizer tok(tiny_config(), unit_norm());
  const auto h = tok.save(bipo_test::source_dir() + "/tests/data/versioning/tokenizer_v1.safetensors");
  WARN("hash " << h);
}

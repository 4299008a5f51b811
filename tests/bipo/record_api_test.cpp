// The record-level APIs that the tools are adapters over: bipo::Generator, bipo::Editor,
// bipo::RecordTokenizer / RecordDetokenizer, bipo::CodeUsage and bipo::read_prompt_file.
#include <catch2/catch.hpp>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <fstream>

#include "bipo/editor.h"
#include "bipo/error.h"
#include "bipo/generator.h"
#include "bipo/token_io.h"
#include "bipo/token_records.h"
#include "motion/stream/record_stream.h"
#include "test_data.h"

using namespace bipo;

namespace {

constexpr int kClipDim = 8;

// A deterministic toy text encoder: each caption's bytes hashed into kClipDim values.
class ToyText : public TextEncoder {
 public:
  torch::Tensor encode(const std::vector<std::string>& texts) override {
    auto out = torch::zeros({static_cast<int64_t>(texts.size()), kClipDim});
    for (size_t i = 0; i < texts.size(); ++i) {
      uint64_t h = fnv1a64(texts[i].data(), texts[i].size());
      for (int d = 0; d < kClipDim; ++d, h = h * 6364136223846793005ULL + 1442695040888963407ULL)
        out[i][d] = static_cast<float>((h >> 40) % 1000) / 500.0f - 1.0f;
    }
    return out;
  }
  int dim() const override { return kClipDim; }
  std::string hash() const override { return "0000000000000abc"; }
  std::string name() const override { return "toy"; }
};

motion::Normalizer unit_norm() {
  motion::Normalizer n;
  n.mean = motion::FloatArray({263});
  n.std = motion::FloatArray({263}, std::vector<float>(263, 1.0f));
  return n;
}

Model tiny_model() {
  torch::manual_seed(5);
  VQConfig vq = VQConfig::uniform(4, 4, kNumCodes);
  vq.depth = 1;
  TransformerConfig c;
  c.embed_dim = 16;
  c.num_layers = 1;
  c.n_head = 2;
  c.block_size = 11;
  c.clip_dim = kClipDim;
  Model m;
  m.path = "tiny.safetensors";
  m.tokenizer = std::make_shared<Tokenizer>(vq, unit_norm());
  m.transformer = BipoTransformer(c);
  m.transformer->eval();
  m.meta["tokenizer"] = m.tokenizer->hash();
  return m;
}

motion::Record feature_record(const std::string& name, int64_t frames, uint64_t seed) {
  auto g = at::detail::createCPUGenerator(seed);
  const auto t = torch::randn({frames, 263}, g, torch::kFloat).contiguous();
  motion::FloatArray f({frames, 263});
  std::copy(t.data_ptr<float>(), t.data_ptr<float>() + t.numel(), f.ptr());
  auto r = motion::Record::features(name, f);
  r.captions = {"a person walks forward"};
  return r;
}

std::vector<uint8_t> bytes_of(const std::vector<motion::Record>& recs) { return motion::encode_record_stream(recs); }

}  // namespace

TEST_CASE("Generator: names, captions, metadata and the same bytes for the same seed", "[record_api]") {
  const Model model = tiny_model();
  auto text = std::make_shared<ToyText>();
  GeneratorOptions o;
  o.seed = 7;
  o.samples = 2;
  o.batch = 3;
  o.output = MotionOutput::kTokens;
  const std::vector<Prompt> prompts = {{"walk", "a person walks", 0, -1}, {"jump", "a person jumps", 16, -1}};
  const Generator gen(model, text, o);
  const auto a = gen.generate(prompts);
  REQUIRE(a.size() == 4);
  CHECK(a[0].name == "walk_0");
  CHECK(a[1].name == "walk_1");
  CHECK(a[3].name == "jump_1");
  CHECK(a[2].captions == std::vector<std::string>{"a person jumps"});
  CHECK(a[2].payload.shape == motion::Shape{kNumParts, 4});  // 16 frames forced = 4 tokens
  CHECK(a[0].meta.at("tokenizer") == model.tokenizer->hash());
  CHECK(a[1].meta.at("generator").at("sample") == 1);
  CHECK(a[1].meta.at("generator").at("text_encoder") == "toy");
  CHECK(bytes_of(gen.generate(prompts)) == bytes_of(a));
  // Each motion has its own streams: the batch size and the other prompts do not change it.
  o.batch = 1;
  CHECK(bytes_of(Generator(model, text, o).generate(prompts)) == bytes_of(a));
  o.first_index = 1;
  const auto tail = Generator(model, text, o).generate({prompts[1]});
  CHECK(bytes_of(tail) == bytes_of({a[2], a[3]}));
  o.batch = 3, o.first_index = 0;
  o.seed = 8;
  CHECK(bytes_of(Generator(model, text, o).generate(prompts)) != bytes_of(a));

  // Features decode the same tokens with the tokenizer: [4 L, 263].
  o.seed = 7;
  o.output = MotionOutput::kFeatures;
  const auto f = Generator(model, text, o).generate(prompts);
  REQUIRE(f.size() == a.size());
  for (size_t i = 0; i < f.size(); ++i) {
    CHECK(f[i].kind == motion::RecordKind::kFeatures);
    CHECK(f[i].payload.shape == motion::Shape{4 * a[i].payload.shape[1], 263});
    CHECK_FALSE(f[i].meta.contains("n_frames"));
    // The same tokens decoded on their own.
    CHECK(f[i].floats().data == model.tokenizer->detokenize(a[i].ints()).data);
  }
}

TEST_CASE("Generator refuses what it cannot do, naming it", "[record_api]") {
  const Model model = tiny_model();
  GeneratorOptions o;
  CHECK_THROWS_WITH(Generator(model, nullptr, o).generate({{"x", "a person walks", 0, -1}}),
                    Catch::Contains("prompt 'x': a text prompt needs a text encoder"));
  CHECK_THROWS_WITH(Generator(model, std::make_shared<ToyText>(), o).generate({}), Catch::Contains("no prompt"));
  o.conditions = torch::zeros({2, kClipDim + 1});
  CHECK_THROWS_WITH(Generator(model, nullptr, o), Catch::Contains("conditions are 9-dim, the model expects 8"));
  o.conditions = torch::zeros({2, kClipDim});
  CHECK_THROWS_WITH(Generator(model, nullptr, o).generate({{"c", "", 0, 2}}),
                    Catch::Contains("no condition row 2"));
  o.samples = 0;
  CHECK_THROWS_WITH(o.validate(), Catch::Contains("samples 0"));
}

TEST_CASE("read_prompt_file: names, lengths, blank lines and the failing line", "[record_api]") {
  const bipo_test::ScopedTempDir dir("record_api_prompts");
  {
    std::ofstream f(dir / "p.txt");
    f << "a person walks\n\n  \na person jumps#40\n";
  }
  const auto p = read_prompt_file(dir / "p.txt", 12, 3);
  REQUIRE(p.size() == 2);
  CHECK(p[0].name == "gen0003");
  CHECK(p[0].frames == 12);
  CHECK(p[1].name == "gen0004");
  CHECK(p[1].text == "a person jumps");
  CHECK(p[1].frames == 40);
  {
    std::ofstream f(dir / "bad.txt");
    f << "fine\n#40\n";
  }
  CHECK_THROWS_WITH(read_prompt_file(dir / "bad.txt"), Catch::Contains("bad.txt': line 2"));
}

TEST_CASE("Editor: tokens outside the edit stay, features outside the edit are the input's", "[record_api]") {
  const Model model = tiny_model();
  auto text = std::make_shared<ToyText>();
  EditorOptions o;
  o.task = EditTask::kInpaint;
  o.seed = 3;
  o.output = MotionOutput::kTokens;

  // Tokens in, tokens out: the kept positions are bit for bit the input's.
  const auto src = model.tokenizer->token_record(feature_record("clip", 40, 1),
                                                 model.tokenizer->tokenize(feature_record("clip", 40, 1).floats()));
  Editor ed(model, text, o);
  const auto out = ed.edit(src, "clip");
  const auto in_t = tokens_from_record(src), out_t = tokens_from_record(out);
  REQUIRE(out_t.sizes() == in_t.sizes());
  const int64_t M = in_t.size(1);
  for (const auto& w : task_windows(EditTask::kInpaint, M)) {
    CHECK(torch::equal(out_t.narrow(1, 0, w.begin), in_t.narrow(1, 0, w.begin)));
    CHECK(torch::equal(out_t.narrow(1, w.end, M - w.end), in_t.narrow(1, w.end, M - w.end)));
  }
  const auto edits = motion::record_edits(out);
  REQUIRE(edits.size() == 1);
  CHECK(edits[0].begin == 4 * (M / 4));
  CHECK(out.meta.at("editor").at("caption") == "a person walks forward");
  CHECK(bytes_of({Editor(model, text, o).edit(src, "clip")}) == bytes_of({out}));

  // Features in (42 frames: two past 4 M), features out, no cross-fade: frames before the edit
  // are the input's exactly.
  o.output = MotionOutput::kFeatures;
  o.crossfade = 0;
  const auto fin = feature_record("f", 42, 2);
  const auto fout = Editor(model, text, o).edit(fin, "f");
  REQUIRE(fout.payload.shape == fin.payload.shape);
  const auto a = fin.floats(), b = fout.floats();
  const int64_t begin = motion::record_edits(fout).at(0).begin;
  CHECK(std::equal(a.data.begin(), a.data.begin() + begin * 263, b.data.begin()));
  CHECK_FALSE(fout.meta.contains("tokenizer"));
}

TEST_CASE("Editor batches in input order and names bad records", "[record_api]") {
  const Model model = tiny_model();
  auto text = std::make_shared<ToyText>();
  EditorOptions o;
  o.frames = {{8, 16}};
  o.parts = {"L_Arm"};
  o.batch = 2;
  o.output = MotionOutput::kTokens;
  Editor ed(model, text, o);
  CHECK(ed.add(feature_record("a", 32, 1), "r0").empty());
  const auto two = ed.add(feature_record("b", 32, 2), "r1");
  REQUIRE(two.size() == 2);
  CHECK(two[0].name == "a");
  CHECK(two[1].name == "b");
  CHECK(motion::record_edits(two[0]).at(0).parts == std::vector<std::string>{"L_Arm"});
  // One at a time, the second as the second record of the input: the same bytes.
  o.batch = 1;
  CHECK(bytes_of({Editor(model, text, o).edit(feature_record("a", 32, 1), "r0")}) == bytes_of({two[0]}));
  o.first_index = 1;
  CHECK(bytes_of({Editor(model, text, o).edit(feature_record("b", 32, 2), "r1")}) == bytes_of({two[1]}));
  auto nocap = feature_record("c", 32, 3);
  nocap.captions.clear();
  CHECK_THROWS_WITH(ed.add(nocap, "'in.bipo': record 2 ('c')"),
                    Catch::StartsWith("'in.bipo': record 2 ('c'): record has no caption: give --text"));
  auto norm = feature_record("d", 32, 4);
  norm.meta["normalized"] = true;
  CHECK_THROWS_WITH(ed.add(norm, "r3"), Catch::Contains("r3: features are normalized"));
  CHECK(ed.finish().empty());

  EditorOptions bad;
  CHECK_THROWS_WITH(bad.validate(), Catch::Contains("exactly one of a task"));
  bad.task = EditTask::kSuffix;
  bad.allow_length_change = true;
  CHECK_THROWS_WITH(bad.validate(), Catch::Contains("--allow-length-change works with --prefix only"));
  bad.allow_length_change = false;
  bad.parts = {"Tail"};
  CHECK_THROWS(bad.validate());
}

TEST_CASE("RecordTokenizer / RecordDetokenizer: batched records equal one-by-one, errors name the record",
          "[record_api]") {
  const Model model = tiny_model();
  const Tokenizer& tok = *model.tokenizer;
  RecordTokenizer enc(tok, 2);
  std::vector<motion::Record> toks;
  for (int i = 0; i < 3; ++i)
    for (auto& r : enc.add(feature_record(fmt::format("c{}", i), 20 + 4 * i, i), "r")) toks.push_back(r);
  CHECK(toks.size() == 2);
  for (auto& r : enc.finish()) toks.push_back(r);
  REQUIRE(toks.size() == 3);
  for (int i = 0; i < 3; ++i) {
    const auto in = feature_record(fmt::format("c{}", i), 20 + 4 * i, i);
    CHECK(toks[i].name == in.name);
    CHECK(toks[i].meta.at("n_frames") == 20 + 4 * i);
    CHECK(toks[i].ints().data == tok.tokenize(in.floats()).data);
  }
  RecordDetokenizer dec(tok, 8);
  for (auto& r : toks) CHECK(dec.add(r, "t").empty());
  const auto feats = dec.finish();
  REQUIRE(feats.size() == 3);
  CHECK(feats[2].payload.shape == motion::Shape{28, 263});
  CHECK(feats[2].captions == toks[2].captions);
  CHECK_FALSE(feats[2].meta.contains("n_frames"));

  CHECK_THROWS_WITH(enc.add(feature_record("short", 3, 1), "'x': record 0 ('short')"),
                    Catch::Contains("'x': record 0 ('short'): expected features [T >= 4, 263], got (3, 263)"));
  CHECK_THROWS_WITH(dec.add(feature_record("f", 8, 1), "'y': record 1"),
                    Catch::Contains("'y': record 1") && Catch::Contains("tokens"));
}

TEST_CASE("CodeUsage counts distinct codes and the perplexity per part", "[record_api]") {
  VQConfig vq = VQConfig::uniform(4, 4, 16);
  CodeUsage u(vq);
  motion::Array<int32_t> t({kNumParts, 4});
  for (int p = 0; p < kNumParts; ++p)
    for (int l = 0; l < 4; ++l) t.data[p * 4 + l] = p == 0 ? l : 5;  // part 0: 4 codes once each
  u.add(t);
  CHECK(u.used(0) == 4);
  CHECK(u.perplexity(0) == Approx(4.0));
  CHECK(u.used(1) == 1);
  CHECK(u.perplexity(1) == Approx(1.0));
  CHECK_THROWS_WITH(u.add(motion::Array<int32_t>({2, 4})), Catch::Contains("expected tokens [6, L], got (2, 4)"));
}

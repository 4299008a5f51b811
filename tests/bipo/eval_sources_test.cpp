#include "bipo/eval_sources.h"

#include <catch2/catch.hpp>

#include <cmath>
#include <set>

#include "bipo/convert.h"
#include "bipo/error.h"
#include "eval_test_data.h"
#include "test_data.h"

using namespace bipo;
using Catch::Matchers::Contains;

namespace {

constexpr int64_t kFeat = 263;
constexpr int64_t kClipDim = 8;

// A deterministic stand-in for a text encoder: a caption's characters hashed into kClipDim values.
class HashText : public TextEncoder {
 public:
  torch::Tensor encode(const std::vector<std::string>& texts) override {
    auto out = torch::zeros({static_cast<int64_t>(texts.size()), kClipDim});
    for (size_t i = 0; i < texts.size(); ++i) {
      uint64_t h = fnv1a64(texts[i].data(), texts[i].size());
      for (int64_t k = 0; k < kClipDim; ++k, h = h * 6364136223846793005ULL + 1442695040888963407ULL)
        out[i][k] = static_cast<double>(h >> 40) / static_cast<double>(1 << 24) - 0.5;
    }
    return out;
  }
  int dim() const override { return kClipDim; }
  std::string hash() const override { return "0000000000000000"; }
  std::string name() const override { return "hash-test"; }
};

motion::Normalizer unit_norm() {
  motion::Normalizer n;
  n.mean = motion::FloatArray({kFeat});
  n.std = motion::FloatArray({kFeat}, std::vector<float>(kFeat, 1.0f));
  return n;
}

std::shared_ptr<Tokenizer> tiny_tokenizer() {
  VQConfig c = VQConfig::uniform(4, 4, kNumCodes);
  c.down_t = 2;
  c.depth = 1;
  torch::manual_seed(3);
  auto tok = std::make_shared<Tokenizer>(c, unit_norm());
  // A fresh quantizer's codebook is zero until training initializes it: draw one, so that codes
  // differ and decode differently.
  torch::NoGradGuard ng;
  for (auto& b : tok->net()->named_buffers())
    if (b.key().find("codebook") != std::string::npos) b.value().normal_();
  tok->update_hash();
  return tok;
}

BipoTransformer tiny_transformer() {
  TransformerConfig c;
  c.embed_dim = 16;
  c.n_head = 2;
  c.num_layers = 2;
  c.block_size = 21;  // 20 tokens = 80 frames: the dataset's clips are shorter
  c.clip_dim = kClipDim;
  torch::manual_seed(11);
  BipoTransformer m(c);
  m->eval();
  return m;
}

struct Fixture {
  bipo_test::ScopedTempDir root{"eval_sources"};
  std::string dir;
  std::vector<EvalClip> clips;
  motion::Normalizer norm;  // the "evaluator's" statistics: mean 0.1, std 2
  motion::WordVectors wv;
  EvalOptions opt;
  std::vector<EvalBatch> batches;
  Fixture() {
    dir = write_dataset(root / "data", 18, "test", kFeat);
    opt.repeats = 1;
    opt.seed = 5;
    opt.diversity_times = 6;
    opt.set.batch_size = 8;
    opt.mm_generations = 3;
    opt.mm_times = 2;
    opt.mm_repeats = 1;
    clips = load_eval_clips(dir, opt.set, kFeat);
    norm = motion::Normalizer::load(dir + "/Mean.npy", dir + "/Std.npy");
    wv = motion::WordVectors::load(wv_dir(), "txt");
    std::mt19937_64 rng(opt.seed);
    batches = sample_eval_epoch(clips, norm, wv, opt.set, rng);
  }
};

// Unnormalized features -> (x - 0.1) / 2, the fixture's evaluator statistics.
torch::Tensor eval_normalized(const motion::FloatArray& f) { return (to_tensor(f) - 0.1) / 2.0; }

void check_padding(const torch::Tensor& motions, const torch::Tensor& lens) {
  REQUIRE(motions.dim() == 3);
  CHECK(motions.size(2) == kFeat);
  CHECK(motions.size(1) <= 196);
  CHECK(torch::isfinite(motions).all().item<bool>());
  for (int64_t i = 0; i < motions.size(0); ++i) {
    const int64_t l = lens[i].item<int64_t>();
    CHECK(l >= 1);
    CHECK(l <= motions.size(1));
    if (l < motions.size(1)) CHECK(motions[i].narrow(0, l, motions.size(1) - l).abs().max().item<float>() == 0.0f);
  }
}

}  // namespace

TEST_CASE("call seeds differ per call and per base seed", "[eval_sources]") {
  std::set<uint64_t> seen;
  for (uint64_t s = 0; s < 4; ++s)
    for (uint64_t c = 0; c < 50; ++c) seen.insert(eval_call_seed(s, c));
  CHECK(seen.size() == 200);
  CHECK(eval_call_seed(9, 3) == eval_call_seed(9, 3));
}

TEST_CASE("t2m source decodes generated tokens and normalizes with the evaluator statistics",
          "[eval_sources]") {
  Fixture fx;
  auto tok = tiny_tokenizer();
  auto model = tiny_transformer();
  auto text = std::make_shared<HashText>();
  SampleOptions so;
  so.seed = 42;
  T2MSource src("BiPO (ours, tiny)", model, tok, text, fx.norm, so);
  CHECK(src.name() == "BiPO (ours, tiny)");
  const auto& b = fx.batches.at(0);
  const auto [motions, lens] = src.generate(b, 0);
  CHECK(motions.size(0) == b.motions.size(0));
  check_padding(motions, lens);
  const auto tl = src.last_token_lengths();
  for (int64_t i = 0; i < tl.size(0); ++i)
    CHECK(lens[i].item<int64_t>() == std::min<int64_t>(4 * std::max<int64_t>(tl[i].item<int64_t>(), 1), 196));

  // The same pipeline by hand: one batched generate with the first call's seed.
  SampleOptions o = so;
  o.seed = eval_call_seed(42, 0);
  const auto res = bipo::generate(model, text->encode(b.captions), o);
  CHECK(torch::equal(res.lengths, tl));
  for (int64_t i = 0; i < res.tokens.size(0); ++i) {
    const auto f = tok->detokenize(to_int32_array(cut_tokens(res.tokens[i], res.lengths[i].item<int64_t>())));
    const auto want = eval_normalized(f);
    CHECK(torch::allclose(motions[i].narrow(0, 0, want.size(0)), want, 1e-4, 1e-5));
  }

  // Deterministic for a seed; the next call (another sample) draws differently.
  T2MSource again("x", model, tok, text, fx.norm, so);
  const auto [m2, l2] = again.generate(b, 0);
  CHECK(torch::equal(m2, motions));
  CHECK(torch::equal(l2, lens));
  const auto [m3, l3] = again.generate(b, 1);
  CHECK_FALSE((m3.sizes() == motions.sizes() && torch::equal(m3, motions)));
}

TEST_CASE("t2m source checks the text encoder and the tokenizer vocabulary", "[eval_sources]") {
  Fixture fx;
  auto model = tiny_transformer();
  auto text = std::make_shared<HashText>();
  VQConfig c = VQConfig::uniform(4, 4, 16);
  c.down_t = 2;
  c.depth = 1;
  auto small = std::make_shared<Tokenizer>(c, unit_norm());
  CHECK_THROWS_WITH(T2MSource("x", model, small, text, fx.norm, {}), Contains("16 codes") && Contains("512"));
  TransformerConfig tc = model->config();
  tc.clip_dim = 12;
  BipoTransformer wide(tc);
  wide->eval();
  CHECK_THROWS_WITH(T2MSource("x", wide, tiny_tokenizer(), text, fx.norm, {}),
                    Contains("8-d conditions") && Contains("12-d"));
  motion::Normalizer bad;
  bad.mean = motion::FloatArray({12});
  bad.std = motion::FloatArray({12}, std::vector<float>(12, 1.0f));
  CHECK_THROWS_WITH(ReconSource("r", tiny_tokenizer(), bad), Contains("12-d") && Contains("263-d"));
}

TEST_CASE("recon source reconstructs the GT crops with their lengths", "[eval_sources]") {
  Fixture fx;
  auto tok = tiny_tokenizer();
  ReconSource src("R", tok, fx.norm);
  const auto& b = fx.batches.at(0);
  const auto [motions, lens] = src.generate(b, 0);
  check_padding(motions, lens);
  CHECK(torch::equal(lens, b.m_lens));
  // Item 0 by hand: denormalize its m frames, tokenize, detokenize, normalize.
  const int64_t m = b.m_lens[0].item<int64_t>();
  const auto gt = to_float_array(b.motions[0].narrow(0, 0, m) * 2.0 + 0.1);
  const auto want = eval_normalized(tok->detokenize(tok->tokenize(gt)));
  CHECK(torch::allclose(motions[0].narrow(0, 0, m), want, 1e-4, 1e-5));
  const auto [m2, l2] = src.generate(b, 3);
  CHECK(torch::equal(m2, motions));
}

TEST_CASE("recon of a tokenizer gives finite metrics through the protocol", "[eval_sources]") {
  Fixture fx;
  auto ev = tiny_evaluator(kFeat);
  ReconSource src("BiPO tokenizer reconstruction", tiny_tokenizer(), fx.norm);
  fx.opt.mm = false;
  const auto row = evaluate_source(ev, src, fx.clips, fx.norm, fx.wv, fx.opt);
  CHECK(row.method == "BiPO tokenizer reconstruction");
  REQUIRE(row.repeats.size() == 1);
  const auto& r = row.repeats[0];
  CHECK(std::isfinite(r.fid));
  CHECK(r.fid >= 0.0);
  CHECK(std::isfinite(r.mm_dist));
  CHECK(std::isfinite(r.diversity));
  CHECK(std::isnan(r.multimodality));
  for (double p : r.r_precision) CHECK((p >= 0.0 && p <= 1.0));
}

TEST_CASE("t2m through the protocol with MultiModality", "[eval_sources]") {
  Fixture fx;
  auto ev = tiny_evaluator(kFeat);
  SampleOptions so;
  so.seed = 1;
  T2MSource src("BiPO (ours, tiny)", tiny_transformer(), tiny_tokenizer(), std::make_shared<HashText>(), fx.norm, so);
  const auto row = evaluate_source(ev, src, fx.clips, fx.norm, fx.wv, fx.opt);
  REQUIRE(row.repeats.size() == 1);
  CHECK(std::isfinite(row.repeats[0].fid));
  CHECK(std::isfinite(row.repeats[0].multimodality));
  CHECK(row.repeats[0].multimodality > 0.0);  // random sampling: the 3 generations differ
  CHECK(row.multimodality.n == 1);
}

TEST_CASE("kept segments fill exactly the positions the task keeps", "[eval_sources]") {
  auto s = kept_segments(EditTask::kInpaint, 196, 49);
  REQUIRE(s.size() == 2);
  CHECK((s[0].frame_begin == 0 && s[0].frame_end == 49 && s[0].token_begin == 0));
  CHECK((s[1].frame_begin == 147 && s[1].frame_end == 196 && s[1].token_begin == 37));
  s = kept_segments(EditTask::kOutpaint, 196, 49);
  REQUIRE(s.size() == 1);
  CHECK((s[0].frame_begin == 49 && s[0].frame_end == 147 && s[0].token_begin == 12));
  s = kept_segments(EditTask::kSuffix, 196, 49);
  CHECK((s[0].frame_begin == 98 && s[0].frame_end == 196 && s[0].token_begin == 25));
  CHECK_THROWS_WITH(kept_segments(EditTask::kPrefix, 190, 49), Contains("m = 190"));
  for (auto task : {EditTask::kInpaint, EditTask::kOutpaint, EditTask::kPrefix, EditTask::kSuffix}) {
    for (int64_t M = 9; M <= 49; ++M) {
      INFO(edit_task_name(task) << " M=" << M);
      std::vector<int> known(M, 0);
      for (const auto& k : kept_segments(task, 4 * M, M))
        for (int64_t p = k.token_begin; p < k.token_begin + (k.frame_end - k.frame_begin) / 4; ++p) {
          REQUIRE(p < M);
          known[p] += 1;
        }
      std::vector<int> regen(M, 0);
      for (const auto& w : task_windows(task, M))
        for (int64_t p = w.begin; p < w.end; ++p) regen[p] = 1;
      for (int64_t p = 0; p < M; ++p) {
        CHECK(known[p] <= 1);
        CHECK_FALSE((known[p] && regen[p]));  // never regenerate a kept token
        // Only outpainting's middle segment can leave a gap that the windows miss.
        if (task != EditTask::kOutpaint) CHECK((known[p] || regen[p]));
      }
    }
  }
}

// What the edit-source tests share: the dataset, a tiny tokenizer and transformer, a text encoder.
struct EditRig {
  Fixture fx;
  std::shared_ptr<Tokenizer> tok = tiny_tokenizer();
  BipoTransformer model = tiny_transformer();
  std::shared_ptr<HashText> text = std::make_shared<HashText>();
};

TEST_CASE("edit sources keep the GT length and are deterministic", "[eval_sources]") {
  EditRig rig;
  auto& [fx, tok, model, text] = rig;
  SampleOptions so;
  so.seed = 8;
  const auto& b = fx.batches.at(0);
  for (auto task : {EditTask::kInpaint, EditTask::kOutpaint, EditTask::kPrefix, EditTask::kSuffix}) {
    INFO(edit_task_name(task));
    EditSource src("edit", task, model, tok, text, fx.norm, so);
    const auto [motions, lens] = src.generate(b, 0);
    check_padding(motions, lens);
    CHECK(torch::equal(lens, b.m_lens));
    EditSource again("edit", task, model, tok, text, fx.norm, so);
    CHECK(torch::equal(again.generate(b, 0).first, motions));
    CHECK_FALSE(torch::equal(again.generate(b, 0).first, motions));  // the next call draws anew
  }
  // The requests: the kept segments' own tokens, END implied at M, the rest regenerated.
  for (auto task : {EditTask::kInpaint, EditTask::kOutpaint, EditTask::kPrefix, EditTask::kSuffix}) {
    INFO(edit_task_name(task));
    EditSource src("edit", task, model, tok, text, fx.norm, so);
    const auto reqs = src.requests(b);
    REQUIRE(reqs.size() == static_cast<size_t>(b.motions.size(0)));
    for (size_t i = 0; i < reqs.size(); ++i) {
      const int64_t m = b.m_lens[i].item<int64_t>(), M = m / 4;
      REQUIRE(reqs[i].tokens.sizes() == torch::IntArrayRef({kNumParts, M}));
      const auto regen = reqs[i].regenerate_mask();  // [6, M]
      for (const auto& k : kept_segments(task, m, M)) {
        const auto gt = to_float_array(b.motions[i].narrow(0, k.frame_begin, k.frame_end - k.frame_begin) * 2.0 + 0.1);
        const auto codes = to_tensor(tok->tokenize(gt)).to(torch::kLong);
        CHECK(torch::equal(reqs[i].tokens.narrow(1, k.token_begin, codes.size(1)), codes));
        CHECK_FALSE(regen.narrow(1, k.token_begin, codes.size(1)).any().item<bool>());
      }
      int64_t n_kept = 0;
      for (const auto& k : kept_segments(task, m, M)) n_kept += (k.frame_end - k.frame_begin) / 4;
      CHECK(regen[0].sum().item<int64_t>() == M - n_kept);
    }
  }
}

TEST_CASE("kept encodings: segments and edge read only the kept frames, whole the whole clip", "[eval_sources]") {
  EditRig rig;
  auto& [fx, tok, model, text] = rig;
  SampleOptions so;
  const auto& b = fx.batches.at(0);
  const int64_t reach = (tok->config().receptive_field() + 3) / 4 * 4;
  auto unnormalized = [&](const EvalBatch& eb, int64_t i, int64_t from, int64_t n) {
    return eb.motions[i].narrow(0, from, n) * 2.0 + 0.1;  // the fixture's evaluator statistics
  };
  bool whole_sees_gt = false;
  for (auto task : {EditTask::kInpaint, EditTask::kOutpaint, EditTask::kPrefix, EditTask::kSuffix}) {
    INFO(edit_task_name(task));
    // The same batch with every frame that no segment keeps replaced by noise.
    EvalBatch noisy = b;
    noisy.motions = b.motions.clone();
    for (int64_t i = 0; i < b.motions.size(0); ++i) {
      const int64_t m = b.m_lens[i].item<int64_t>();
      auto keep = torch::zeros({m}, torch::kBool);
      for (const auto& k : kept_segments(task, m, m / 4)) keep.narrow(0, k.frame_begin, k.frame_end - k.frame_begin).fill_(true);
      auto rows = noisy.motions[i].narrow(0, 0, m);
      rows.copy_(torch::where(keep.unsqueeze(1), rows, torch::randn_like(rows) * 3.0));
    }
    EditSource seg("e", task, model, tok, text, fx.norm, so, KeptEncoding::kSegments);
    EditSource edge("e", task, model, tok, text, fx.norm, so, KeptEncoding::kEdge);
    EditSource whole("e", task, model, tok, text, fx.norm, so, KeptEncoding::kWhole);
    const auto rs = seg.requests(b), re = edge.requests(b), rw = whole.requests(b);
    const auto ns = seg.requests(noisy), ne = edge.requests(noisy), nw = whole.requests(noisy);
    for (size_t i = 0; i < rs.size(); ++i) {
      const int64_t ii = static_cast<int64_t>(i), m = b.m_lens[ii].item<int64_t>(), M = m / 4;
      CHECK(torch::equal(rs[i].tokens, ns[i].tokens));
      CHECK(torch::equal(re[i].tokens, ne[i].tokens));
      whole_sees_gt = whole_sees_gt || !torch::equal(rw[i].tokens, nw[i].tokens);
      CHECK(torch::equal(re[i].regenerate_mask(), rs[i].regenerate_mask()));
      CHECK(torch::equal(rw[i].regenerate_mask(), rs[i].regenerate_mask()));
      const auto all = to_tensor(tok->tokenize(to_float_array(unnormalized(b, ii, 0, m)))).to(torch::kLong);
      for (const auto& k : kept_segments(task, m, M)) {
        const int64_t len = k.frame_end - k.frame_begin, n = len / 4;
        if (n == 0) continue;
        CHECK(torch::equal(rw[i].tokens.narrow(1, k.token_begin, n), all.narrow(1, k.token_begin, n)));
        const auto f = unnormalized(b, ii, k.frame_begin, len);
        const int64_t left = k.frame_begin > 0 ? reach : 0, right = k.frame_end < m ? reach : 0;
        const auto ext = torch::cat({f.narrow(0, 0, 1).repeat({left, 1}), f, f.narrow(0, len - 1, 1).repeat({right, 1})});
        const auto codes = to_tensor(tok->tokenize(to_float_array(ext.contiguous()))).to(torch::kLong);
        CHECK(torch::equal(re[i].tokens.narrow(1, k.token_begin, n), codes.narrow(1, left / 4, n)));
      }
    }
  }
  CHECK(whole_sees_gt);  // the regenerated span's GT reaches the codes next to a cut
  CHECK_THROWS_WITH(parse_kept_encoding("zeros"), Contains("segments, edge or whole"));
  for (auto e : {KeptEncoding::kSegments, KeptEncoding::kEdge, KeptEncoding::kWhole})
    CHECK(parse_kept_encoding(kept_encoding_name(e)) == e);
}

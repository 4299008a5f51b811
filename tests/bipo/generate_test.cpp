#include "bipo/generate.h"

#include <catch2/catch.hpp>

#include "bipo/error.h"
#include "test_data.h"

using namespace bipo;

namespace {

// A tiny random model whose logits are O(1) (like the parity fixture), so decisions are not ties.
BipoTransformer tiny_model(int64_t block_size = 11, uint64_t seed = 5) {
  TransformerConfig c;
  c.embed_dim = 16;
  c.n_head = 2;
  c.num_layers = 2;
  c.block_size = block_size;
  c.clip_dim = 8;
  torch::manual_seed(seed);
  BipoTransformer m(c);
  torch::NoGradGuard ng;
  for (auto& p : m->named_parameters()) {
    if (p.key().find("pos_embed") != std::string::npos) continue;
    if (p.value().dim() >= 2)
      p.value().normal_(0.0, 1.0 / std::sqrt(static_cast<double>(p.value().size(-1))));
    else
      p.value().normal_(0.0, 0.1);
  }
  for (auto& p : m->named_parameters())
    if (p.key().find("tok_emb") != std::string::npos) p.value().normal_(0.0, 1.0);
  m->eval();
  return m;
}

}  // namespace

TEST_CASE("sample options validate rejects each bad field", "[generate]") {
  TransformerConfig cfg;
  CHECK_NOTHROW(SampleOptions{}.validate(cfg));
  SampleOptions o;
  o.temperature = 0;
  CHECK_THROWS_WITH(o.validate(cfg), Catch::Contains("temperature must be > 0, got 0"));
  o = {};
  o.top_k = -1;
  CHECK_THROWS_WITH(o.validate(cfg), Catch::Contains("top-k must be in [0, 513]"));
  o = {};
  o.length = 51;
  CHECK_THROWS_WITH(o.validate(cfg), Catch::Contains("length must be in [1, 50] tokens"));
}

TEST_CASE("KV cache gives the same logits and greedy tokens as recomputing the prefix", "[generate][kv]") {
  auto m = tiny_model(21);
  torch::manual_seed(3);
  const auto clip = torch::randn({3, 8});
  SampleOptions o;
  o.greedy = true;
  o.kv_cache = true;
  const auto cached = run_ar_phase(m, clip, o);
  o.kv_cache = false;
  const auto full = run_ar_phase(m, clip, o);
  CHECK(torch::equal(cached.tokens, full.tokens));
  const double err = (cached.logits - full.logits).abs().max().item<double>();
  CHECK(err <= 1e-5);
  CHECK(full.logits.abs().max().item<double>() > 0.5);  // a meaningful comparison
  // And the full generation (AR + refinement) agrees.
  o.kv_cache = true;
  const auto a = generate(m, clip, o);
  o.kv_cache = false;
  const auto b = generate(m, clip, o);
  CHECK(torch::equal(a.tokens, b.tokens));
}

TEST_CASE("generation is deterministic for a seed and varies with it", "[generate]") {
  auto m = tiny_model();
  torch::manual_seed(4);
  const auto clip = torch::randn({4, 8});
  SampleOptions o;
  o.seed = 11;
  const auto a = generate(m, clip, o);
  const auto b = generate(m, clip, o);
  CHECK(torch::equal(a.tokens, b.tokens));
  o.seed = 12;
  const auto c = generate(m, clip, o);
  CHECK_FALSE(torch::equal(a.tokens, c.tokens));
  REQUIRE(a.tokens.sizes() == torch::IntArrayRef({4, 6, 10}));
  CHECK(a.tokens.max().item<int64_t>() <= kEndId);
  CHECK(a.tokens.min().item<int64_t>() >= 0);
}

TEST_CASE("no-refine returns the AR tokens and refine changes only even positions", "[generate]") {
  auto m = tiny_model();
  torch::manual_seed(5);
  const auto clip = torch::randn({2, 8});
  SampleOptions o;
  o.seed = 3;
  const auto full = generate(m, clip, o);
  o.refine = false;
  const auto ar = generate(m, clip, o);
  CHECK(torch::equal(ar.tokens, ar.phase1));
  CHECK(torch::equal(full.phase1, ar.phase1));
  const auto odd = torch::arange(1, 10, 2);
  CHECK(torch::equal(full.tokens.index_select(2, odd), full.phase1.index_select(2, odd)));
}

TEST_CASE("forced length bans END before it and writes END then PAD", "[generate]") {
  auto m = tiny_model();
  torch::manual_seed(6);
  const auto clip = torch::randn({3, 8});
  SampleOptions o;
  o.seed = 9;
  o.length = 6;
  const auto r = generate(m, clip, o);
  CHECK(torch::equal(r.lengths, torch::full({3}, 6, torch::kLong)));
  const auto head = r.tokens.narrow(2, 0, 6);
  CHECK(head.lt(kEndId).all().item<bool>());
  CHECK(r.tokens.select(2, 6).eq(kEndId).all().item<bool>());
  CHECK(r.tokens.narrow(2, 7, 3).eq(kPadId).all().item<bool>());
}

TEST_CASE("top-k 1 equals greedy and temperature keeps determinism", "[generate]") {
  auto m = tiny_model();
  torch::manual_seed(7);
  const auto clip = torch::randn({2, 8});
  SampleOptions g;
  g.greedy = true;
  SampleOptions k1;
  k1.top_k = 1;
  k1.seed = 99;
  CHECK(torch::equal(generate(m, clip, g).tokens, generate(m, clip, k1).tokens));
  SampleOptions t;
  t.temperature = 0.7;
  t.seed = 5;
  CHECK(torch::equal(generate(m, clip, t).tokens, generate(m, clip, t).tokens));
}

TEST_CASE("sample_tokens honours ban_end and top-k", "[generate]") {
  auto logits = torch::full({2, kNumClasses}, -10.0f);
  logits[0][kEndId] = 10.0f;
  logits[0][3] = 5.0f;
  logits[1][7] = 1.0f;
  logits[1][8] = 0.9f;
  auto gen = at::detail::createCPUGenerator(1);
  SampleOptions greedy;
  greedy.greedy = true;
  CHECK(sample_tokens(logits, greedy, gen, true)[0].item<int64_t>() == 3);
  CHECK(sample_tokens(logits, greedy, gen, false)[0].item<int64_t>() == kEndId);
  SampleOptions k2;
  k2.top_k = 2;
  for (int i = 0; i < 20; ++i) {
    const int64_t v = sample_tokens(logits, k2, gen)[1].item<int64_t>();
    CHECK((v == 7 || v == 8));
  }
}

TEST_CASE("decode_lengths and cut_tokens follow the official rule", "[generate]") {
  auto t = torch::zeros({2, 6, 5}, torch::kLong);
  t[0][2][3] = kEndId;
  t[0][4][1] = kEndId;
  t[0][4][4] = kEndId;
  t[1][0][0] = kEndId;
  const auto L = decode_lengths(t);
  CHECK(L[0].item<int64_t>() == 1);
  CHECK(L[1].item<int64_t>() == 0);
  CHECK(torch::equal(cut_tokens(t[1], 0), torch::ones({6, 1}, torch::kLong)));
  CHECK(cut_tokens(t[0], 3).sizes() == torch::IntArrayRef({6, 3}));
  CHECK(decode_lengths(torch::zeros({1, 6, 5}, torch::kLong))[0].item<int64_t>() == 5);
}

TEST_CASE("refine passes: K passes fill every masked position and keep the known ones", "[generate][refine]") {
  auto m = tiny_model(21);
  torch::manual_seed(8);
  const int64_t B = 3, T = 20;
  const auto clip = torch::randn({B, 8});
  auto tokens = torch::randint(0, kEndId, {B, kNumParts, T}, torch::kLong);
  auto fill = torch::zeros({B, kNumParts, T}, torch::kBool);
  fill.slice(2, 0, T, 2).fill_(true);  // the even positions, as the official refinement
  fill[1][2].narrow(0, 1, 3).fill_(true);  // and a few more in one part of one row
  SampleOptions o;
  o.greedy = true;
  o.refine_passes = 1;
  // One pass: every masked position is the argmax of one bidirectional pass over the masked input.
  auto g0 = at::detail::createCPUGenerator(0);
  const auto one = fill_masked(m, clip, tokens, fill, o, g0, false);
  {
    torch::NoGradGuard ng;
    const auto masked = tokens.masked_fill(fill, kMaskId);
    const auto out = m->forward_bi(masked, clip, {}, {});
    const auto want = torch::stack(out, 1).narrow(2, 1, T).argmax(-1);
    CHECK(torch::equal(one, torch::where(fill, want, tokens)));
  }
  for (int64_t K : {2, 5, 10}) {
    o.greedy = false;
    o.seed = 4;
    o.refine_passes = K;
    auto gens = sampling_streams(o, B, kRefineSalt);
    const auto r = fill_masked(m, clip, tokens, fill, o, gens, /*ban_end=*/true);
    INFO("K = " << K);
    CHECK(torch::equal(r.masked_select(fill.logical_not()), tokens.masked_select(fill.logical_not())));
    CHECK(r.masked_select(fill).lt(kEndId).all().item<bool>());  // no MASK left, END banned
    auto again = sampling_streams(o, B, kRefineSalt);
    CHECK(torch::equal(r, fill_masked(m, clip, tokens, fill, o, again, true)));
  }
  // In greedy mode more passes give more context: K = number of masked positions per part
  // commits one position a pass, in confidence order, so the result can differ from K = 1.
  o = {};
  o.greedy = true;
  o.refine_passes = 13;
  auto g = sampling_streams(o, B);
  const auto many = fill_masked(m, clip, tokens, fill, o, g, false);
  CHECK(torch::equal(many.masked_select(fill.logical_not()), tokens.masked_select(fill.logical_not())));
  CHECK_FALSE(torch::equal(many, one));
}

TEST_CASE("refine passes: generate uses them, and 0 is the official refinement", "[generate][refine]") {
  auto m = tiny_model();
  torch::manual_seed(9);
  const auto clip = torch::randn({2, 8});
  SampleOptions o;
  o.seed = 6;
  const auto exact = generate(m, clip, o);
  o.refine_passes = 3;
  const auto fast = generate(m, clip, o);
  CHECK(torch::equal(fast.phase1, exact.phase1));  // the AR phase is shared
  const auto odd = torch::arange(1, 10, 2);
  CHECK(torch::equal(fast.tokens.index_select(2, odd), exact.tokens.index_select(2, odd)));
  CHECK_FALSE(torch::equal(fast.tokens, exact.tokens));
  o.refine_passes = 51;
  CHECK_THROWS_WITH(o.validate(m->config()), Catch::Contains("refine passes must be in [0, 10]"));
}

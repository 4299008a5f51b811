#include "bipo/threads.h"

#include <catch2/catch.hpp>

#include <atomic>
#include <stdexcept>

#include "bipo/error.h"
#include "bipo/generate.h"
#include "bipo/transformer.h"

using namespace bipo;

namespace {

TransformerConfig small_config() {
  TransformerConfig c;
  c.clip_dim = 16;
  c.block_size = 11;
  c.num_layers = 3;
  c.n_head = 2;
  c.embed_dim = 16;
  return c;
}

// Restores the pool size a test changed.
struct PoolSize {
  int before = part_threads();
  ~PoolSize() { set_part_threads(before); }
};

bool same_bytes(const std::vector<torch::Tensor>& a, const std::vector<torch::Tensor>& b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i)
    if (a[i].sizes() != b[i].sizes() || !torch::equal(a[i], b[i])) return false;
  return true;
}

}  // namespace

TEST_CASE("parallel_parts runs every task once and rethrows the first error", "[threads]") {
  PoolSize keep;
  for (int n : {1, 2, 3, 6}) {
    set_part_threads(n);
    CHECK(part_threads() == n);
    std::vector<std::atomic<int>> hits(6);
    parallel_parts(6, [&](int p) { hits[static_cast<size_t>(p)]++; });
    for (auto& h : hits) CHECK(h.load() == 1);
    CHECK_THROWS_WITH(parallel_parts(6, [](int p) {
                        if (p == 4) throw std::runtime_error("task 4 failed");
                      }),
                      "task 4 failed");
    // The pool still works after a failed job.
    std::atomic<int> sum{0};
    parallel_parts(6, [&](int p) { sum += p; });
    CHECK(sum.load() == 15);
  }
  CHECK_THROWS_AS(set_part_threads(0), Error);
  CHECK_THROWS_AS(set_part_threads(65), Error);
}

TEST_CASE("parallel_parts runs tasks with the caller's autograd mode and restores the BLAS threads",
          "[threads]") {
  PoolSize keep;
  set_part_threads(3);
  const int blas_before = blas_threads();
  for (bool grad : {false, true}) {
    c10::AutoGradMode g(grad);
    std::vector<int> seen(6, -1);
    parallel_parts(6, [&](int p) {
      seen[static_cast<size_t>(p)] = c10::GradMode::is_enabled() ? 1 : 0;
      if (blas_before > 0) CHECK(blas_threads() == 1);
    });
    for (int s : seen) CHECK(s == (grad ? 1 : 0));
  }
  CHECK(blas_threads() == blas_before);
}

TEST_CASE("an inference forward gives the same bytes for every pool size", "[threads]") {
  PoolSize keep;
  torch::manual_seed(7);
  BipoTransformer model(small_config());
  model->eval();
  torch::NoGradGuard ng;
  const int64_t B = 2, t = 6;
  const auto clip = torch::randn({B, 16});
  auto ids = torch::randint(0, kNumCodes, {B, kNumParts, t});
  ids.select(2, 2).fill_(kMaskId);
  std::vector<std::vector<torch::Tensor>> ar, bi, row, steps;
  for (int n : {1, 2, 3, 6}) {
    set_part_threads(n);
    ar.push_back(model->forward_ar(ids, clip));
    bi.push_back(model->forward_bi(ids, clip));
    ForwardOptions fo;
    fo.only_position = 3;
    row.push_back(model->forward_bi(ids, clip, {}, fo));
    auto cache = model->make_cache(B);
    const auto cond = model->condition_embeddings(clip);
    std::vector<torch::Tensor> s;
    for (int64_t k = 0; k <= t; ++k) {
      auto out = model->step(cache, cond, k == 0 ? torch::Tensor() : ids.select(2, k - 1));
      s.push_back(torch::stack(out, 1));
    }
    steps.push_back(s);
  }
  for (size_t i = 1; i < ar.size(); ++i) {
    CHECK(same_bytes(ar[0], ar[i]));
    CHECK(same_bytes(bi[0], bi[i]));
    CHECK(same_bytes(row[0], row[i]));
    CHECK(same_bytes(steps[0], steps[i]));
  }
  // The one-row last layer agrees with the whole forward's row, up to float rounding.
  for (int p = 0; p < kNumParts; ++p) {
    CHECK(row[0][static_cast<size_t>(p)].sizes() == torch::IntArrayRef({B, 1, kNumClasses}));
    CHECK(torch::allclose(row[0][static_cast<size_t>(p)], bi[0][static_cast<size_t>(p)].narrow(1, 3, 1), 1e-5, 1e-5));
  }
  // The KV-cached steps agree with the recomputed AR forward.
  for (int64_t k = 0; k <= t; ++k)
    for (int p = 0; p < kNumParts; ++p)
      CHECK(torch::allclose(steps[0][static_cast<size_t>(k)].select(1, p),
                            ar[0][static_cast<size_t>(p)].select(1, k), 1e-5, 1e-5));
}

TEST_CASE("the raw AR step agrees with the torch step", "[threads][kv]") {
  torch::NoGradGuard ng;
  for (bool fuse : {true, false}) {
    torch::manual_seed(5);
    auto cfg = small_config();
    cfg.use_fuse = fuse;
    BipoTransformer model(cfg);
    model->eval();
    for (int64_t B : {1, 3}) {
      const auto clip = torch::randn({B, 16});
      const auto ids = torch::randint(0, kNumCodes, {B, kNumParts, cfg.max_tokens()});
      const auto cond = model->condition_embeddings(clip);
      auto raw = model->make_cache(B);
      auto ref = model->make_cache(B, /*raw=*/false);
      REQUIRE(raw.work);
      REQUIRE_FALSE(ref.work);
      for (int64_t k = 0; k < cfg.block_size; ++k) {
        const auto last = k == 0 ? torch::Tensor() : ids.select(2, k - 1);
        const auto a = torch::stack(model->step(raw, cond, last), 1);
        const auto b = torch::stack(model->step(ref, cond, last), 1);
        INFO("fuse " << fuse << ", batch " << B << ", step " << k << ", max diff " << (a - b).abs().max().item<float>());
        CHECK(torch::allclose(a, b, 1e-5, 1e-5));
      }
      CHECK(raw.length == cfg.block_size);
      // The raw step wrote the same keys and values.
      for (size_t i = 0; i < raw.k.size(); ++i) CHECK(torch::allclose(raw.k[i], ref.k[i], 1e-5, 1e-5));
    }
  }
}

TEST_CASE("the raw bidirectional pass agrees with the torch modules", "[threads][bi]") {
  torch::NoGradGuard ng;
  for (bool fuse : {true, false}) {
    torch::manual_seed(9);
    auto cfg = small_config();
    cfg.use_fuse = fuse;
    BipoTransformer model(cfg);
    model->eval();
    for (int64_t B : {1, 2}) {
      const int64_t t = cfg.max_tokens();
      const auto clip = torch::randn({B, 16});
      auto ids = torch::randint(0, kNumCodes, {B, kNumParts, t});
      ids.slice(2, 0, t, 2).fill_(kMaskId);  // as in the refinement
      ids[0][1][3] = kMaskId;
      for (int64_t row : {int64_t{-1}, int64_t{0}, int64_t{3}, t + 1}) {
        ForwardOptions fo;
        fo.only_position = row;
        model->raw_inference = true;
        const auto a = model->forward_bi(ids, clip, {}, fo);
        model->raw_inference = false;
        const auto b = model->forward_bi(ids, clip, {}, fo);
        for (int p = 0; p < kNumParts; ++p) {
          const auto& x = a[static_cast<size_t>(p)];
          const auto& y = b[static_cast<size_t>(p)];
          INFO("fuse " << fuse << ", batch " << B << ", row " << row << ", part " << p);
          REQUIRE(x.sizes() == y.sizes());
          INFO("max diff " << (x - y).abs().max().item<float>());
          CHECK(torch::allclose(x, y, 1e-5, 1e-5));
        }
      }
    }
    model->raw_inference = true;
  }
}

TEST_CASE("greedy generation gives the same tokens for every pool size", "[threads]") {
  PoolSize keep;
  torch::manual_seed(11);
  BipoTransformer model(small_config());
  model->eval();
  const auto clip = torch::randn({3, 16});
  SampleOptions opts;
  opts.greedy = true;
  std::vector<torch::Tensor> tokens;
  for (int n : {1, 2, 6}) {
    set_part_threads(n);
    tokens.push_back(generate(model, clip, opts).tokens);
  }
  CHECK(torch::equal(tokens[0], tokens[1]));
  CHECK(torch::equal(tokens[0], tokens[2]));
}

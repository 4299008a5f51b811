#include <catch2/catch.hpp>

#include "bipo/vqvae.h"

using namespace bipo;

namespace {

bool close(const torch::Tensor& a, const std::vector<float>& b, double tol = 1e-6) {
  const auto e = torch::tensor(b).view(a.sizes());
  return (a.to(torch::kFloat32) - e).abs().max().item<double>() <= tol;
}

}  // namespace

// Expected values come from running the official QuantizeEMAReset (mu 0.99, 4 codes of dim 2)
// on the same two batches in training mode; only the numbers are kept here.
TEST_CASE("quantizer EMA update and dead code reset match the official semantics", "[quantizer]") {
  Quantizer q(4, 2, 0.99);
  q->train();
  // Batch 1, [N=1, C=2, T=4]: the first training call initializes the codebook from it.
  const auto x1 = torch::tensor({1.0f, 0.0f, -1.0f, 2.0f, 0.5f, 1.5f, 0.0f, -2.0f}).view({1, 2, 4});
  auto o1 = q->forward(x1);
  CHECK(q->initialized());
  CHECK(close(q->codebook(), {1.0f, 0.5f, 0.0f, 1.5f, -1.0f, 0.0f, 2.0f, -2.0f}));
  CHECK(o1.commit.item<float>() == Approx(0.0).margin(1e-7));
  CHECK(o1.perplexity.item<float>() == Approx(3.9999985694885254).epsilon(1e-6));
  CHECK(torch::equal(o1.indices, torch::tensor({0, 1, 2, 3}, torch::kInt64)));

  // Batch 2, T=6: codes 0, 0, 0, 3, 3, 2 (with the old codebook). Code 1 gets nothing, its
  // count decays to 0.99 < 1 and it is reset to the batch's vector 1.
  const auto x2 = torch::tensor({1.1f, 0.9f, 1.0f, 2.2f, 2.0f, -0.8f, 0.4f, 0.6f, 0.5f, -1.8f, -2.1f, 0.1f})
                      .view({1, 2, 6});
  auto o2 = q->forward(x2);
  CHECK(torch::equal(o2.indices, torch::tensor({0, 0, 0, 3, 3, 2}, torch::kInt64)));
  CHECK(close(q->codebook(), {1.0f, 0.5f, 0.8999999761581421f, 0.6000000238418579f,
                              -0.9980000257492065f, 0.0010000000474974513f, 2.0019803047180176f,
                              -1.9990099668502808f}));
  const auto ema = q->ema_state();
  CHECK(close(ema[0].second, {1.0199999809265137f, 0.5099999904632568f, 0.0f, 1.4850000143051147f,
                              -0.9980000257492065f, 0.0010000000474974513f, 2.0220000743865967f,
                              -2.0190000534057617f}));
  CHECK(close(ema[1].second, {1.0199999809265137f, 0.9900000095367432f, 1.0f, 1.0099999904632568f}));
  CHECK(o2.commit.item<float>() == Approx(0.015000001527369022).epsilon(1e-5));
  CHECK(o2.perplexity.item<float>() == Approx(2.7494583129882812).epsilon(1e-6));
  // Straight-through: the forward value is the quantized vector.
  CHECK(close(o2.quantized.permute({0, 2, 1}).reshape({-1}),
              {1.0f, 0.5f, 1.0f, 0.5f, 1.0f, 0.5f, 2.0f, -2.0f, 2.0f, -2.0f, -1.0f, 0.0f}));
}

TEST_CASE("quantizer tiles a small first batch with small noise", "[quantizer]") {
  Quantizer q(8, 3, 0.99);
  q->train();
  torch::Generator gen = at::detail::createCPUGenerator(7);
  const auto x = torch::randn({1, 3, 2});
  q->forward(x, &gen);
  const auto flat = x.permute({0, 2, 1}).reshape({2, 3});
  for (int k = 0; k < 8; ++k) {
    const double d = (q->codebook()[k] - flat[k % 2]).abs().max().item<double>();
    CHECK(d > 0.0);
    CHECK(d < 0.05);  // noise std 0.01 / sqrt(3)
  }
}

TEST_CASE("quantizer EMA state round trip and eval mode leaves the codebook", "[quantizer]") {
  Quantizer a(4, 2, 0.99), b(4, 2, 0.99);
  a->train();
  const auto x = torch::randn({2, 2, 4});
  a->forward(x);
  b->codebook().copy_(a->codebook());
  b->set_ema_state(a->ema_state());
  b->train();
  const auto y = torch::randn({2, 2, 4});
  a->forward(y);
  b->forward(y);
  CHECK(torch::equal(a->codebook(), b->codebook()));
  const auto before = a->codebook().clone();
  a->eval();
  a->forward(torch::randn({1, 2, 4}));
  CHECK(torch::equal(a->codebook(), before));
  CHECK_THROWS_WITH(b->set_ema_state({}), Catch::Contains("code_sum"));
}

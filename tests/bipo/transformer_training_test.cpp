#include "bipo_train/transformer_training.h"

#include <catch2/catch.hpp>

#include "bipo/error.h"
#include "bipo/generate.h"

using namespace bipo;

TEST_CASE("transformer training options validate each field", "[train_trans]") {
  CHECK_NOTHROW(TransformerTrainOptions{}.validate());
  auto bad = [](auto mutate, const char* msg) {
    TransformerTrainOptions o;
    mutate(o);
    CHECK_THROWS_WITH(o.validate(), Catch::Contains(msg));
  };
  bad([](auto& o) { o.occlusion_prob = 1.5; }, "occlusion_prob must be in [0, 1], got 1.5");
  bad([](auto& o) { o.lambda = -0.1; }, "lambda");
  bad([](auto& o) { o.pkeep = 0; }, "pkeep must be in (0, 1]");
  bad([](auto& o) { o.bi_mask_min = 0.9; o.bi_mask_max = 0.5; }, "above bi_mask_max");
  bad([](auto& o) { o.lr = 0; }, "lr must be > 0");
  bad([](auto& o) { o.beta2 = 1.0; }, "betas");
  bad([](auto& o) { o.milestones = {10, 5}; }, "milestones must increase");
}

TEST_CASE("part token loss ignores PAD and rescales like the official code", "[train_trans]") {
  // Uniform logits: CE = log(513) at every non-PAD position; the rescale gives the mean over
  // those positions, whatever the padding.
  auto logits = torch::zeros({2, 5, kNumClasses});
  const std::vector<int64_t> v = {3, 4, kEndId, kPadId, kPadId, 1, 2, 3, 4, kEndId};
  auto targets = torch::tensor(v, torch::kLong).view({2, 5});
  CHECK(part_token_loss(logits, targets).item<double>() == Approx(std::log(513.0)).epsilon(1e-5));
}

TEST_CASE("bidirectional training masks 50 to 100 percent per sample and part", "[train_trans]") {
  TransformerConfig c;
  c.embed_dim = 16;
  c.n_head = 2;
  c.num_layers = 1;
  c.block_size = 21;
  c.clip_dim = 4;
  TransformerTrainer tr(BipoTransformer(c), TransformerTrainOptions{});
  auto ids = torch::randint(0, 512, {8, 6, 20}, torch::kLong);
  auto [masked, visible] = tr.bi_mask(ids);
  const auto hidden = visible.logical_not().sum(2);  // [8, 6]
  CHECK(hidden.min().item<int64_t>() >= 10);
  CHECK(hidden.max().item<int64_t>() <= 20);
  CHECK(torch::equal(masked.eq(kMaskId), visible.logical_not()));
  auto corrupted = tr.corrupt(torch::randint(0, 512, {64, 6, 21}, torch::kLong));
  const double kept = corrupted.ne(kMaskId).to(torch::kFloat).mean().item<double>();
  CHECK(kept == Approx(0.4).margin(0.05));
}

TEST_CASE("a tiny transformer trained on fixed token sequences reproduces them", "[train_trans][slow]") {
  TransformerConfig c;
  c.embed_dim = 32;
  c.n_head = 4;
  c.num_layers = 2;
  c.block_size = 11;
  c.clip_dim = 8;
  c.dropout = 0.0;
  torch::manual_seed(0);
  BipoTransformer model(c);
  // Three clips of 4, 7 and 10 tokens with distinct conditions.
  const int64_t lens[3] = {4, 7, 10};
  auto targets = torch::full({3, 6, 11}, kPadId, torch::kLong);
  auto g = at::detail::createCPUGenerator(42);
  for (int b = 0; b < 3; ++b) {
    targets[b].narrow(1, 0, lens[b]).copy_(torch::randint(0, 512, {6, lens[b]}, g, torch::kLong));
    targets[b].select(1, lens[b]).fill_(kEndId);
  }
  const auto clip = torch::randn({3, 8}, g) * 3;
  TransformerTrainOptions o;
  o.lr = 3e-3;
  o.pkeep = 0.8;
  o.weight_decay = 0;
  TransformerTrainer tr(model, o);
  double first = 0, last = 0;
  for (int it = 0; it < 400; ++it) {
    const auto s = tr.step({targets, clip});
    if (it == 0) first = s.loss;
    last = s.loss;
  }
  CHECK(last < 0.1 * first);
  model->eval();
  SampleOptions so;
  so.greedy = true;
  const auto r = generate(model, clip, so);
  for (int b = 0; b < 3; ++b) {
    INFO("clip " << b);
    CHECK(r.lengths[b].item<int64_t>() == lens[b]);
    CHECK(torch::equal(cut_tokens(r.tokens[b], lens[b]), targets[b].narrow(1, 0, lens[b])));
  }
}

TEST_CASE("micro-batches with gradient accumulation give the whole batch's step", "[train_trans]") {
  TransformerConfig c;
  c.embed_dim = 16;
  c.n_head = 2;
  c.num_layers = 2;
  c.block_size = 11;
  c.clip_dim = 8;
  c.dropout = 0.0;  // dropout draws follow the chunks; everything else is per row or per step
  auto g = at::detail::createCPUGenerator(7);
  auto targets = torch::full({7, 6, 11}, kPadId, torch::kLong);
  for (int b = 0; b < 7; ++b) {
    const int64_t len = 3 + b;
    targets[b].narrow(1, 0, len).copy_(torch::randint(0, 512, {6, len}, g, torch::kLong));
    targets[b].select(1, len).fill_(kEndId);
  }
  const auto clip = torch::randn({7, 8}, g);
  auto train = [&](int64_t micro) {
    torch::manual_seed(3);
    BipoTransformer model(c);
    TransformerTrainOptions o;
    o.micro_batch = micro;
    o.lr = 1e-3;
    TransformerTrainer tr(model, o);
    std::vector<double> losses;
    for (int it = 0; it < 3; ++it) losses.push_back(tr.step({targets, clip, 5}).loss);
    return std::make_pair(model, losses);
  };
  auto [whole, l0] = train(0);
  for (int64_t micro : {1, 3, 7, 100}) {
    INFO("micro-batch " << micro);
    auto [chunked, l1] = train(micro);
    for (int it = 0; it < 3; ++it) CHECK(l1[it] == Approx(l0[it]).epsilon(1e-5));
    const auto a = whole->parameters(), b = chunked->parameters();
    REQUIRE(a.size() == b.size());
    double worst = 0;
    for (size_t i = 0; i < a.size(); ++i) worst = std::max(worst, (a[i] - b[i]).abs().max().item<double>());
    CHECK(worst < 1e-5);
  }
  TransformerTrainOptions bad;
  bad.micro_batch = -1;
  CHECK_THROWS_WITH(bad.validate(), Catch::Contains("micro_batch must be >= 0"));
}

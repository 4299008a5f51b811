#include "bipo/transformer.h"

#include <catch2/catch.hpp>

#include "bipo/error.h"
#include "bipo/generate.h"
#include "bipo/state_dict.h"
#include "motion/io/npy.h"
#include "test_data.h"

using namespace bipo;

namespace {

torch::Tensor npy_tensor(const std::string& rel) {
  const auto a = motion::read_npy(bipo_test::data_path(rel));
  std::vector<int64_t> shape(a.shape.begin(), a.shape.end());
  if (a.dtype == motion::DType::kF32) {
    auto t = torch::empty(shape, torch::kFloat);
    std::memcpy(t.data_ptr(), a.bytes.data(), a.bytes.size());
    return t;
  }
  if (a.dtype == motion::DType::kI64) {
    auto t = torch::empty(shape, torch::kLong);
    std::memcpy(t.data_ptr(), a.bytes.data(), a.bytes.size());
    return t;
  }
  FAIL("unexpected dtype in " << rel);
  return {};
}

// The six per-part [B, t] arrays `<prefix>_<Part>.npy` stacked to [B, 6, t].
torch::Tensor part_ids(const std::string& prefix) {
  std::vector<torch::Tensor> v;
  for (const auto& n : part_names()) v.push_back(npy_tensor("parity/" + prefix + "_" + n + ".npy"));
  return torch::stack(v, 1);
}

BipoTransformer parity_model() {
  static BipoTransformer m = load_transformer(bipo_test::data_path("parity/trans.safetensors"));
  return m;
}

double max_abs(const torch::Tensor& a, const torch::Tensor& b) {
  REQUIRE(a.sizes() == b.sizes());
  return (a - b).abs().max().item<double>();
}

}  // namespace

TEST_CASE("transformer config validate rejects each bad field", "[transformer]") {
  CHECK_NOTHROW(TransformerConfig{}.validate());
  auto bad = [](auto mutate, const char* msg) {
    TransformerConfig c;
    mutate(c);
    CHECK_THROWS_WITH(c.validate(), Catch::Contains(msg));
  };
  bad([](auto& c) { c.clip_dim = 0; }, "clip_dim must be positive, got 0");
  bad([](auto& c) { c.num_layers = -1; }, "num_layers must be positive");
  bad([](auto& c) { c.n_head = 0; }, "n_head must be positive");
  bad([](auto& c) { c.fc_rate = 0; }, "fc_rate must be positive");
  bad([](auto& c) { c.block_size = 50; }, "block_size must be odd and >= 3, got 50");
  bad([](auto& c) { c.embed_dim = 20; }, "multiple of 8, got 20");
  bad([](auto& c) { c.n_head = 3; }, "not a multiple of n_head 3");
  bad([](auto& c) { c.num_mlp_layers = 1; }, "num_mlp_layers must be >= 2");
  bad([](auto& c) { c.dropout = 1.0; }, "dropout must be in [0, 1)");
}

TEST_CASE("transformer config json round trip and official keys", "[transformer]") {
  TransformerConfig c;
  c.embed_dim = 32;
  c.n_head = 4;
  c.num_layers = 2;
  const auto back = TransformerConfig::from_json(c.to_json());
  CHECK(back.embed_dim == 32);
  CHECK(back.n_head == 4);
  CHECK(back.num_layers == 2);
  CHECK(back.block_size == 51);
  CHECK_THROWS_WITH(TransformerConfig::from_json(R"({"parts_embed_dim": {"Root": 8}})"),
                    Catch::Contains("no entry for part 'R_Leg'"));
  CHECK_THROWS_WITH(TransformerConfig::from_json(R"({"fuse_ver": "V2"})"), Catch::Contains("V2"));
}

TEST_CASE("transformer state_dict keys and shapes follow the official model", "[transformer]") {
  BipoTransformer m(TransformerConfig{});
  const auto sd = module_state(*m);
  CHECK(sd.size() == 2184);
  CHECK(sd.at("Root_tok_emb.weight").sizes() == torch::IntArrayRef({515, 256}));
  CHECK(sd.at("L_Arm_fuse_13.mlp.0.weight").sizes() == torch::IntArrayRef({768, 1280}));
  CHECK(sd.at("L_Arm_fuse_13.mlp.4.weight").sizes() == torch::IntArrayRef({256, 256}));
  CHECK(sd.at("R_Leg_block_13.attn.mask_").sizes() == torch::IntArrayRef({1, 1, 52, 52}));
  CHECK(sd.at("Backbone_head.weight").sizes() == torch::IntArrayRef({513, 256}));
  CHECK(sd.count("Root_ln_0.weight") == 0);
  CHECK(sd.count("Root_fuse_0.mlp.0.weight") == 0);
  CHECK(sd.count("Root_head.bias") == 0);
  int64_t n = 0;
  for (const auto& p : m->parameters())
    if (p.requires_grad()) n += p.numel();
  // Per part: tok 515*256 + cond 512*256+256 + 14 blocks * 789760 + 13 * (LN 512 + fuse 1246464)
  // + ln_f 512 + head 513*256 = 27662336; six parts: 165.97M (§3.2).
  CHECK(n == 6 * 27662336);
}

TEST_CASE("part names and part_index", "[transformer]") {
  CHECK(part_index("Root") == 0);
  CHECK(part_index("L_Arm") == 5);
  CHECK_THROWS_WITH(part_index("Tail"), Catch::Contains("unknown body part 'Tail'") &&
                                            Catch::Contains("Backbone"));
}

TEST_CASE("causal visibility is j <= i", "[transformer][mask]") {
  const auto m = causal_visibility(7);
  for (int i = 0; i < 7; ++i)
    for (int j = 0; j < 7; ++j) CHECK(m[i][j].item<bool>() == (j <= i));
}

TEST_CASE("hybrid visibility follows the rule of section 3.5", "[transformer][mask]") {
  torch::manual_seed(7);
  const int64_t B = 5, T = 13;
  auto a = torch::rand({B, T}) > 0.5;
  a.select(1, 0).fill_(true);
  const auto m = hybrid_visibility(a);
  REQUIRE(m.sizes() == torch::IntArrayRef({B, T, T}));
  auto acc = a.accessor<bool, 2>();
  auto macc = m.accessor<bool, 3>();
  for (int b = 0; b < B; ++b)
    for (int i = 0; i < T; ++i)
      for (int j = 0; j < T; ++j) {
        const bool expected = acc[b][j] || (!acc[b][i] && j <= i);
        CHECK(macc[b][i][j] == expected);
      }
  // The official mechanics: max(tril * query_mask, key_mask) with 0/1 float tensors.
  auto af = a.to(torch::kFloat);
  auto tril = torch::ones({T, T}).tril().unsqueeze(0);
  auto query_mask = (1 - af.unsqueeze(2)).expand({B, T, T});
  auto key_mask = af.unsqueeze(1).expand({B, T, T});
  auto official = torch::max(tril * query_mask, key_mask).ne(0);
  CHECK(torch::equal(official, m));
  // A visible query never sees a masked key; every row sees the condition.
  for (int b = 0; b < B; ++b)
    for (int i = 0; i < T; ++i) {
      CHECK(macc[b][i][0]);
      if (acc[b][i])
        for (int j = 0; j < T; ++j)
          if (!acc[b][j]) CHECK_FALSE(macc[b][i][j]);
    }
}

TEST_CASE("bidirectional visibility and appended id", "[transformer][mask]") {
  const std::vector<int64_t> v = {3, kMaskId, 7, kMaskId, 12, 9, kMaskId, 0, kEndId, kPadId,
                                  5, 6, 7, kPadId, kPadId, 4, 4, 4, 4, kMaskId};
  auto ids = torch::tensor(v, torch::kLong).view({4, 5});
  const auto vis = bidirectional_sequence_visibility(ids);
  REQUIRE(vis.sizes() == torch::IntArrayRef({4, 7}));
  CHECK(torch::equal(vis[0], torch::tensor({1, 1, 0, 1, 0, 1, 1}).to(torch::kBool)));
  CHECK(torch::equal(vis[1], torch::tensor({1, 1, 0, 1, 1, 1, 1}).to(torch::kBool)));
  const auto app = appended_ids(ids);
  CHECK(torch::equal(app, torch::tensor({kEndId, kPadId, kPadId, kEndId}, torch::kLong)));
}

TEST_CASE("official ar0 ar and bi logits match the parity fixture", "[transformer][golden]") {
  auto m = parity_model();
  torch::NoGradGuard ng;
  const auto clip1 = npy_tensor("parity/clip1.npy");
  const auto clip2 = npy_tensor("parity/clip2.npy");
  const auto ar_ids = part_ids("ar_ids");
  const auto bi_ids = part_ids("bi_ids");
  const auto ar0 = m->forward_ar(torch::empty({1, 6, 0}, torch::kLong), clip1);
  const auto ar = m->forward_ar(ar_ids, clip2);
  const auto bi = m->forward_bi(bi_ids, clip2);
  double worst[3] = {0, 0, 0};
  for (int p = 0; p < kNumParts; ++p) {
    const auto& n = part_names()[p];
    INFO(n);
    const double e0 = max_abs(ar0[p], npy_tensor("parity/ar0_logits_" + n + ".npy"));
    const double e1 = max_abs(ar[p], npy_tensor("parity/ar_logits_" + n + ".npy"));
    const double e2 = max_abs(bi[p], npy_tensor("parity/bi_logits_" + n + ".npy"));
    CHECK(e0 <= 3e-5);
    CHECK(e1 <= 3e-5);
    CHECK(e2 <= 3e-5);
    worst[0] = std::max(worst[0], e0);
    worst[1] = std::max(worst[1], e1);
    worst[2] = std::max(worst[2], e2);
  }
  WARN("parity max abs error: ar0 " << worst[0] << ", ar " << worst[1] << ", bi " << worst[2]);
  // only_position gives the same row as the full head.
  ForwardOptions opt;
  opt.only_position = 17;
  const auto one = m->forward_bi(bi_ids, clip2, {}, opt);
  for (int p = 0; p < kNumParts; ++p) CHECK(max_abs(one[p].squeeze(1), bi[p].select(1, 17)) <= 1e-6);
}

TEST_CASE("fusion and masks matter for the parity logits", "[transformer][golden]") {
  // Occlusion with prob 1 zeroes every fuse input: the logits must move far beyond tolerance,
  // so the parity test above would notice a missing fusion.
  auto m = parity_model();
  torch::NoGradGuard ng;
  const auto clip2 = npy_tensor("parity/clip2.npy");
  const auto ar_ids = part_ids("ar_ids");
  ForwardOptions opt;
  opt.occlusion_prob = 1.0;
  opt.generator = at::detail::createCPUGenerator(1);
  const auto occluded = m->forward_ar(ar_ids, clip2, opt);
  CHECK(max_abs(occluded[0], npy_tensor("parity/ar_logits_Root.npy")) > 0.1);
}

TEST_CASE("official pth checkpoint loads like the safetensors", "[transformer][golden]") {
  const auto path = bipo_test::data_path("parity/trans.pth");
  StateDict sd;
  try {
    sd = read_torch_checkpoint(path, "trans");
  } catch (const Error& e) {
    if (std::string(e.what()).find("not implemented") != std::string::npos)
      bipo_test::skip("read_torch_checkpoint is not implemented on this branch yet");
    throw;
  }
  auto m = load_transformer(path, 4);
  const auto ref = module_state(*parity_model());
  for (const auto& [k, v] : module_state(*m)) {
    INFO(k);
    CHECK(torch::equal(v, ref.at(k)));
  }
}

TEST_CASE("transformer rejects bad inputs with shapes in the message", "[transformer]") {
  auto m = parity_model();
  torch::NoGradGuard ng;
  CHECK_THROWS_WITH(m->forward_ar(torch::zeros({1, 5, 3}, torch::kLong), torch::zeros({1, 512})),
                    Catch::Contains("[B, 6, t]"));
  CHECK_THROWS_WITH(m->forward_ar(torch::zeros({1, 6, 51}, torch::kLong), torch::zeros({1, 512})),
                    Catch::Contains("got 51"));
  CHECK_THROWS_WITH(m->forward_ar(torch::full({1, 6, 3}, 515, torch::kLong), torch::zeros({1, 512})),
                    Catch::Contains("[0, 514]"));
  CHECK_THROWS_WITH(m->forward_bi(torch::zeros({2, 6, 3}, torch::kLong), torch::zeros({1, 512})),
                    Catch::Contains("condition must be [2, 512]"));
  CHECK_THROWS_WITH(load_transformer("/nonexistent/x.safetensors"), Catch::Contains("x.safetensors"));
}

TEST_CASE("greedy generation matches the official sample_batch", "[transformer][generate][golden]") {
  auto m = parity_model();
  const auto clip2 = npy_tensor("parity/clip2.npy");
  SampleOptions opts;
  opts.greedy = true;
  for (bool cached : {true, false}) {
    INFO("kv cache " << cached);
    opts.kv_cache = cached;
    const auto r = generate(m, clip2, opts);
    CHECK(torch::equal(r.phase1, part_ids("dec_phase1")));
    CHECK(torch::equal(r.tokens, part_ids("dec_tokens")));
    CHECK(torch::equal(r.lengths, npy_tensor("parity/dec_lengths.npy")));
  }
}

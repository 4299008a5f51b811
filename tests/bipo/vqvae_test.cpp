#include "bipo/transformer.h"
#include "bipo/vqvae.h"

#include <catch2/catch.hpp>
#include <fmt/format.h>
#include <cstring>
#include <fstream>
#include <sstream>

#include "bipo/convert.h"
#include "bipo/error.h"
#include "bipo/state_dict.h"
#include "motion/io/file.h"
#include "motion/io/npy.h"
#include "motion/core/parts.h"
#include "test_data.h"

using namespace bipo;

namespace {

const char* kParts[] = {"Root", "R_Leg", "L_Leg", "Backbone", "R_Arm", "L_Arm"};

// The parity vq_dec_*.npy files are Fortran order (the README says C order), which
// motion::read_npy rejects by design: read those by hand. float32 little-endian only.
torch::Tensor npy_fortran(const std::string& path) {
  const auto bytes = motion::read_file(path);
  REQUIRE(bytes.size() > 10);
  const size_t hlen = bytes[8] | (bytes[9] << 8);
  const std::string header(bytes.begin() + 10, bytes.begin() + 10 + hlen);
  REQUIRE(header.find("'<f4'") != std::string::npos);
  const auto a = header.find("'shape': (") + 10, b = header.find(')', a);
  std::vector<int64_t> shape;
  std::stringstream ss(header.substr(a, b - a));
  for (std::string tok; std::getline(ss, tok, ',');)
    if (tok.find_first_of("0123456789") != std::string::npos) shape.push_back(std::stoll(tok));
  std::vector<int64_t> rev(shape.rbegin(), shape.rend()), perm;
  for (int64_t d = static_cast<int64_t>(shape.size()) - 1; d >= 0; --d) perm.push_back(d);
  auto t = torch::empty(rev, torch::kFloat32);
  REQUIRE(bytes.size() - 10 - hlen == static_cast<size_t>(t.numel() * 4));
  std::memcpy(t.data_ptr(), bytes.data() + 10 + hlen, bytes.size() - 10 - hlen);
  return t.permute(perm).contiguous();
}

torch::Tensor npy(const std::string& rel) {
  const auto path = bipo_test::data_path("parity/" + rel);
  const auto bytes = motion::read_file(path);
  if (std::string(bytes.begin(), bytes.begin() + std::min<size_t>(bytes.size(), 128))
          .find("'fortran_order': True") != std::string::npos)
    return npy_fortran(path);
  return to_tensor(motion::read_npy(path));
}

VQConfig parity_config() {
  std::ifstream f(bipo_test::data_path("parity/config.json"));
  return VQConfig::from_json(nlohmann::json::parse(f).at("vq"));
}

double max_abs(const torch::Tensor& a, const torch::Tensor& b) {
  REQUIRE(a.sizes() == b.sizes());
  return (a.to(torch::kFloat64) - b.to(torch::kFloat64)).abs().max().item<double>();
}

void check_parity(PartVQVAE& net) {
  torch::NoGradGuard ng;
  net->eval();
  std::vector<torch::Tensor> parts, idx;
  for (const char* p : kParts) {
    parts.push_back(npy(fmt::format("vq_parts_in_{}.npy", p)));
    idx.push_back(npy(fmt::format("vq_idx_{}.npy", p)));
  }
  const auto lat = net->encode_latent(parts);
  const auto codes = net->encode(parts);
  const auto dec = net->decode(idx);
  std::vector<motion::FloatArray> dec_parts;
  for (int p = 0; p < 6; ++p) {
    INFO(kParts[p]);
    const double e_enc = max_abs(lat[p], npy(fmt::format("vq_enc_{}.npy", kParts[p])));
    CHECK(e_enc <= 5e-6);
    CHECK(torch::equal(codes[p], idx[p]));
    const double e_dec = max_abs(dec[p], npy(fmt::format("vq_dec_{}.npy", kParts[p])));
    CHECK(e_dec <= 5e-6);
    WARN(fmt::format("{}: enc {:.2e} dec {:.2e}", kParts[p], e_enc, e_dec));
    dec_parts.push_back(to_float_array(dec[p][0]));
  }
  const auto merged = to_tensor(motion::merge_parts(dec_parts)).unsqueeze(0);
  CHECK(max_abs(merged, npy("vq_merged.npy")) <= 5e-6);
}

}  // namespace

TEST_CASE("vq config validate rejects each bad field", "[vqvae]") {
  CHECK_NOTHROW(VQConfig::paper().validate());
  auto bad = [](auto edit, const char* msg) {
    VQConfig c = VQConfig::paper();
    edit(c);
    CHECK_THROWS_WITH(c.validate(), Catch::Contains(msg));
  };
  bad([](VQConfig& c) { c.parts.clear(); }, "parts");
  bad([](VQConfig& c) { c.parts[1].name = "Root"; }, "used twice");
  bad([](VQConfig& c) { c.parts[0].input_dim = 0; }, "parts[0] ('Root').input_dim = 0");
  bad([](VQConfig& c) { c.parts[2].width = -1; }, ".width = -1");
  bad([](VQConfig& c) { c.parts[3].code_dim = 0; }, ".code_dim = 0");
  bad([](VQConfig& c) { c.parts[4].n_codes = 1; }, ".n_codes = 1");
  bad([](VQConfig& c) { c.down_t = -1; }, "down_t = -1");
  bad([](VQConfig& c) { c.stride_t = 3; }, "stride_t = 3");
  bad([](VQConfig& c) { c.depth = 0; }, "depth = 0");
  bad([](VQConfig& c) { c.dilation_growth_rate = 0; }, "dilation_growth_rate = 0");
  bad([](VQConfig& c) { c.mu = 1.0; }, "mu = 1");
}

TEST_CASE("vq config json round trip", "[vqvae]") {
  const auto c = VQConfig::uniform(8, 12, 32);
  const auto back = VQConfig::from_json(c.to_json());
  CHECK(back.to_json() == c.to_json());
  CHECK_THROWS_WITH(VQConfig::from_json(nlohmann::json::parse(R"({"parts": [{"name": "Root"}]})")),
                    Catch::Contains("VQ config"));
}

// Found by fuzz_model_config: nlohmann's get<int>() cast a float such as 1e30 to int (undefined
// behaviour) and wrapped 2^32 + 4 to 4, which then passed validation.
TEST_CASE("vq and transformer configs refuse non-integer and out-of-range sizes", "[vqvae][fuzz]") {
  auto vq_with = [](const std::string& n_codes) {
    auto j = VQConfig::uniform(8, 8, 16).to_json();
    j["parts"][2]["n_codes"] = nlohmann::json::parse(n_codes);
    return j;
  };
  CHECK(VQConfig::from_json(vq_with("16")).parts[2].n_codes == 16);
  CHECK_THROWS_WITH(VQConfig::from_json(vq_with("1e30")), "VQ config: n_codes must be an integer, got 1e+30");
  CHECK_THROWS_WITH(VQConfig::from_json(vq_with("16.0")), "VQ config: n_codes must be an integer, got 16.0");
  CHECK_THROWS_WITH(VQConfig::from_json(vq_with("4294967300")), "VQ config: n_codes = 4294967300 is out of range");
  CHECK_THROWS_WITH(VQConfig::from_json(vq_with("-4294967292")), "VQ config: n_codes = -4294967292 is out of range");
  CHECK_THROWS_WITH(TransformerConfig::from_json(R"({"num_layers": 1e300})"),
                    "transformer config: num_layers must be an integer, got 1e+300");
  CHECK_THROWS_WITH(TransformerConfig::from_json(R"({"n_head": 18446744073709551615})"),
                    "transformer config: n_head = 18446744073709551615 is out of range");
  CHECK_THROWS_WITH(
      TransformerConfig::from_json(
          R"({"parts_embed_dim": {"Root": 1.5e9, "R_Leg": 8, "L_Leg": 8, "Backbone": 8, "R_Arm": 8, "L_Arm": 8}})"),
      "transformer config: parts_embed_dim.Root must be an integer, got 1500000000.0");
}

TEST_CASE("paper vq-vae has the official keys and shapes", "[vqvae]") {
  PartVQVAE net(VQConfig::paper());
  const auto sd = module_state(*net);
  CHECK(sd.size() == 402);
  CHECK(sd.at("vqvae.enc_Root.model.0.weight").sizes() == torch::IntArrayRef({64, 7, 3}));
  CHECK(sd.at("vqvae.enc_R_Leg.model.2.0.weight").sizes() == torch::IntArrayRef({128, 128, 4}));
  CHECK(sd.at("vqvae.enc_Root.model.3.1.model.2.conv2.weight").sizes() ==
        torch::IntArrayRef({64, 64, 1}));
  CHECK(sd.at("vqvae.dec_L_Arm.model.3.2.weight").sizes() == torch::IntArrayRef({128, 128, 3}));
  CHECK(sd.at("vqvae.dec_Backbone.model.6.weight").sizes() == torch::IntArrayRef({60, 128, 3}));
  CHECK(sd.at("vqvae.quantizer_Root.codebook").sizes() == torch::IntArrayRef({512, 64}));
  int64_t n = 0;
  for (const auto& p : net->parameters()) n += p.numel();
  CHECK(n > 6'300'000);
  CHECK(n < 6'400'000);  // 6.35M without codebooks (spec 2.6)
}

TEST_CASE("vq-vae shapes and bad input errors", "[vqvae]") {
  torch::manual_seed(0);
  PartVQVAE net(VQConfig::uniform(8, 8, 16));
  net->eval();
  torch::NoGradGuard ng;
  std::vector<torch::Tensor> parts;
  for (const auto& p : net->config().parts) parts.push_back(torch::randn({2, 20, p.input_dim}));
  const auto idx = net->encode(parts);
  REQUIRE(idx.size() == 6);
  CHECK(idx[3].sizes() == torch::IntArrayRef({2, 5}));
  const auto dec = net->decode(idx);
  CHECK(dec[1].sizes() == torch::IntArrayRef({2, 20, 50}));
  auto bad = parts;
  bad[2] = torch::randn({2, 18, 50});
  CHECK_THROWS_WITH(net->encode(bad), Catch::Contains("part 2 ('L_Leg')") &&
                                          Catch::Contains("[2, 18, 50]"));
  auto bad_idx = idx;
  bad_idx[0] = bad_idx[0].clone().fill_(16);
  CHECK_THROWS_WITH(net->decode(bad_idx), Catch::Contains("code index 16 out of range 0..15"));
}

TEST_CASE("vq-vae matches the official code on the parity window (pth)", "[vqvae][golden]") {
  PartVQVAE net(parity_config());
  load_into(*net, read_torch_checkpoint(bipo_test::data_path("parity/vq.pth"), "net"), "vq.pth");
  check_parity(net);
}

TEST_CASE("vq-vae matches the official code on the parity window (safetensors)", "[vqvae][golden]") {
  PartVQVAE net(parity_config());
  load_into(*net, read_safetensors(bipo_test::data_path("parity/vq.safetensors")).tensors,
            "vq.safetensors");
  check_parity(net);
}

TEST_CASE("receptive_field is the span of input frames one code depends on", "[vqvae]") {
  CHECK(VQConfig::paper().receptive_field() == 176);
  // Measured: the frames whose gradient reaches one latent in the middle of a long clip.
  for (auto [down_t, depth, growth] : {std::tuple{2, 1, 3}, std::tuple{1, 2, 2}, std::tuple{2, 3, 3}}) {
    VQConfig c = VQConfig::uniform(8, 8);
    c.down_t = down_t;
    c.depth = depth;
    c.dilation_growth_rate = growth;
    INFO("down_t " << down_t << " depth " << depth << " growth " << growth);
    torch::manual_seed(5);
    Encoder enc(c.parts[1], c);
    const int64_t T = 4 * c.receptive_field();
    auto x = torch::randn({1, c.parts[1].input_dim, T}, torch::requires_grad());
    auto z = enc->forward(x);
    z.select(2, z.size(2) / 2).sum().backward();
    const auto used = x.grad().abs().sum(1).squeeze(0).ne(0).nonzero().squeeze(1);
    REQUIRE(used.numel() > 0);
    CHECK(used.max().item<int64_t>() - used.min().item<int64_t>() + 1 == c.receptive_field());
  }
}

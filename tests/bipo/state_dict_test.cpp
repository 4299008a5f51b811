#include "bipo/state_dict.h"

#include <catch2/catch.hpp>

#include "bipo/error.h"
#include "test_data.h"

using namespace bipo;

TEST_CASE("safetensors write then read keeps names dtypes and values", "[state_dict]") {
  const auto dir = bipo_test::temp_dir("safetensors_rt");
  StateDict sd;
  sd["a.weight"] = torch::randn({3, 4});
  sd["b"] = torch::arange(5, torch::kInt64);
  sd["scalar"] = torch::tensor(2.5);
  write_safetensors(dir + "/x.safetensors", sd, {{"format", "pt"}});
  const auto back = read_safetensors(dir + "/x.safetensors");
  REQUIRE(back.tensors.size() == 3);
  CHECK(back.metadata.at("format") == "pt");
  for (const auto& [k, v] : sd) CHECK(torch::equal(back.tensors.at(k), v));
}

TEST_CASE("official vq.pth and vq.safetensors hold the same tensors", "[state_dict][golden]") {
  const auto pth = read_torch_checkpoint(bipo_test::data_path("parity/vq.pth"), "net");
  const auto st = read_safetensors(bipo_test::data_path("parity/vq.safetensors")).tensors;
  REQUIRE(pth.size() == st.size());
  for (const auto& [k, v] : st) {
    INFO(k);
    REQUIRE(pth.count(k));
    CHECK(torch::equal(pth.at(k), v));
  }
  CHECK(pth.count("vqvae.enc_Root.model.0.weight"));
  CHECK_THROWS_WITH(read_torch_checkpoint(bipo_test::data_path("parity/vq.pth"), "trans"),
                    Catch::Contains("no key 'trans'") && Catch::Contains("net"));
}

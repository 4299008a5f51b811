#include "bipo/state_dict.h"

#include <catch2/catch.hpp>

#include "bipo/error.h"
#include "motion/io/file.h"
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

TEST_CASE("torch checkpoint reader rejects corrupt and truncated files", "[state_dict][golden]") {
  const auto bytes = motion::read_file(bipo_test::data_path("parity/vq.pth"));
  const auto dir = bipo_test::temp_dir("corrupt_pth");
  auto try_read = [&](const std::vector<uint8_t>& b) {
    motion::write_file_atomic(dir + "/x.pth", b.data(), b.size());
    read_torch_checkpoint(dir + "/x.pth", "net");
  };
  // Truncations: the central directory is at the end, so every cut loses it.
  for (size_t n : {size_t{0}, size_t{10}, size_t{1000}, bytes.size() / 2, bytes.size() - 1}) {
    INFO(n);
    CHECK_THROWS_AS(try_read(std::vector<uint8_t>(bytes.begin(), bytes.begin() + n)), Error);
  }
  CHECK_THROWS_WITH(try_read({}), Catch::Contains("not a zip archive"));
  // A corrupt byte in the pickle or in tensor data is caught by the CRC.
  auto bad = bytes;
  bad[200] ^= 0x20;
  CHECK_THROWS_WITH(try_read(bad), Catch::Contains("CRC-32 mismatch") && Catch::Contains("vq/data.pkl"));
  bad = bytes;
  bad[bytes.size() / 2] ^= 0x01;
  CHECK_THROWS_AS(try_read(bad), Error);
}

TEST_CASE("torch checkpoint unpickler refuses globals outside the allow-list", "[state_dict]") {
  // A torch.save()-style archive whose pickle calls os.system: stored entries, CRC fixed up.
  const std::string pkl = std::string("\x80\x02") + "cos\nsystem\nX\x02\x00\x00\x00id\x85R.";
  auto crc32 = [](const std::string& s) {
    uint32_t c = 0xFFFFFFFF;
    for (unsigned char ch : s) {
      c ^= ch;
      for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xEDB88320u & (0u - (c & 1u)));
    }
    return ~c;
  };
  const std::string name = "x/data.pkl";
  auto u16 = [](std::string& o, uint16_t v) { o.push_back(char(v & 0xff)); o.push_back(char(v >> 8)); };
  auto u32 = [&](std::string& o, uint32_t v) { u16(o, v & 0xffff); u16(o, v >> 16); };
  std::string z;
  u32(z, 0x04034b50); u16(z, 20); u16(z, 0); u16(z, 0); u16(z, 0); u16(z, 0);
  u32(z, crc32(pkl)); u32(z, pkl.size()); u32(z, pkl.size()); u16(z, name.size()); u16(z, 0);
  z += name + pkl;
  const uint32_t cd = z.size();
  u32(z, 0x02014b50); u16(z, 20); u16(z, 20); u16(z, 0); u16(z, 0); u16(z, 0); u16(z, 0);
  u32(z, crc32(pkl)); u32(z, pkl.size()); u32(z, pkl.size()); u16(z, name.size()); u16(z, 0);
  u16(z, 0); u16(z, 0); u16(z, 0); u32(z, 0); u32(z, 0);
  z += name;
  const uint32_t cd_size = z.size() - cd;
  u32(z, 0x06054b50); u16(z, 0); u16(z, 0); u16(z, 1); u16(z, 1); u32(z, cd_size); u32(z, cd); u16(z, 0);
  const auto dir = bipo_test::temp_dir("evil_pth");
  motion::write_file_atomic(dir + "/evil.pth", z.data(), z.size());
  CHECK_THROWS_WITH(read_torch_checkpoint(dir + "/evil.pth"),
                    Catch::Contains("global 'os.system' is not allowed"));
}

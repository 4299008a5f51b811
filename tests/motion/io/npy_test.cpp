#include "motion/io/npy.h"

#include <catch2/catch.hpp>

#include <cstring>
#include <filesystem>

#include "motion/core/error.h"
#include "test_data.h"

using namespace motion;

namespace {
std::vector<uint8_t> header_image(const std::string& dict, int major = 1) {
  std::string h = dict;
  const size_t prefix = major == 1 ? 10 : 12;
  while ((prefix + h.size() + 1) % 64) h.push_back(' ');
  h.push_back('\n');
  std::vector<uint8_t> out = {0x93, 'N', 'U', 'M', 'P', 'Y', static_cast<uint8_t>(major), 0};
  out.push_back(h.size() & 0xff);
  out.push_back((h.size() >> 8) & 0xff);
  if (major != 1) { out.push_back(0); out.push_back(0); }
  out.insert(out.end(), h.begin(), h.end());
  return out;
}
}  // namespace

TEST_CASE("npy round trip keeps dtype shape and bytes", "[npy]") {
  FloatArray a({2, 3}, {1, 2, 3, 4, 5, 6.5f});
  const auto img = encode_npy(make_npy(a));
  REQUIRE((img.size() - 6 * sizeof(float)) % 64 == 0);  // header padded to 64 bytes
  const auto b = parse_npy(img.data(), img.size(), "mem");
  CHECK(b.dtype == DType::kF32);
  CHECK(b.shape == Shape{2, 3});
  CHECK(b.to<float>().data == a.data);

  IntArray i({4}, {-1, 0, 7, 1LL << 40});
  const auto ii = encode_npy(make_npy(i));
  CHECK(parse_npy(ii.data(), ii.size(), "mem").to<int64_t>().data == i.data);

  DoubleArray s(Shape{}, {3.25});
  const auto ss = encode_npy(make_npy(s));
  const auto sb = parse_npy(ss.data(), ss.size(), "mem");
  CHECK(sb.shape.empty());
  CHECK(sb.to<double>().data[0] == 3.25);
}

TEST_CASE("npy reads versions 2 and 3 and converts dtypes", "[npy]") {
  for (int major : {2, 3}) {
    auto img = header_image("{'descr': '<i2', 'fortran_order': False, 'shape': (3,), }", major);
    const int16_t v[3] = {-5, 0, 300};
    img.insert(img.end(), reinterpret_cast<const uint8_t*>(v), reinterpret_cast<const uint8_t*>(v) + 6);
    const auto a = parse_npy(img.data(), img.size(), "mem");
    CHECK(a.to<float>().data == std::vector<float>{-5, 0, 300});
  }
}

TEST_CASE("npy rejects bad input with clear messages", "[npy]") {
  auto fails_with = [](std::vector<uint8_t> img, const std::string& needle) {
    try {
      parse_npy(img.data(), img.size(), "'x.npy'");
      FAIL("no error for " << needle);
    } catch (const Error& e) {
      INFO(e.what());
      CHECK(std::string(e.what()).find(needle) != std::string::npos);
      CHECK(std::string(e.what()).find("'x.npy'") != std::string::npos);
    }
  };
  fails_with({1, 2, 3}, "not a .npy file");
  fails_with(header_image("{'descr': '>f4', 'fortran_order': False, 'shape': (1,), }"), "big-endian");
  fails_with(header_image("{'descr': '<f4', 'fortran_order': True, 'shape': (2, 3), }"), "Fortran");
  fails_with(header_image("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }"), "truncated data");
  fails_with(header_image("{'descr': '|O', 'fortran_order': False, 'shape': (1,), }"), "unsupported dtype");
  fails_with(header_image("{'descr': '<f4', 'shape': (1,), }"), "lacks");
  auto img = header_image("{'descr': '<f4', 'fortran_order': False, 'shape': (1,), }");
  img[6] = 9;
  fails_with(img, "version 9.0");
  auto cut = header_image("{'descr': '<f4', 'fortran_order': False, 'shape': (1,), }");
  cut.resize(30);
  fails_with(cut, "truncated .npy header");
}

TEST_CASE("write_npy is atomic and read_npy names a missing file", "[npy][io]") {
  const auto dir = bipo_test::temp_dir("npy_atomic");
  const auto path = dir + "/a.npy";
  write_npy(path, FloatArray({1}, {42.f}));
  CHECK(read_npy_f32(path).data[0] == 42.f);
  size_t n_files = 0;
  for (auto& e : std::filesystem::directory_iterator(dir)) { (void)e; ++n_files; }
  CHECK(n_files == 1);  // no temporary left behind
  CHECK_THROWS_WITH(read_npy(dir + "/nope.npy"), Catch::Contains("nope.npy") && Catch::Contains("no such file"));
}

TEST_CASE("npy reads the shared HumanML3D sample statistics", "[npy][golden]") {
  const auto mean = read_npy(bipo_test::data_path("humanml3d-samples/Mean.npy"));
  CHECK(mean.dtype == DType::kF32);
  CHECK(mean.shape == Shape{263});
}

TEST_CASE("write_npy to a device writes in place and keeps the device", "[npy][io]") {
  if (!std::filesystem::is_character_file("/dev/null")) bipo_test::skip("/dev/null is not a character device here");
  write_npy("/dev/null", FloatArray({1}, {1.f}));
  CHECK(std::filesystem::is_character_file("/dev/null"));
}

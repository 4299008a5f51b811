#include "motion/io/npz_write.h"

#include <catch2/catch.hpp>

#include "motion/core/error.h"
#include "motion/io/file.h"
#include "motion/io/npy.h"
#include "motion/io/zip.h"
#include "test_data.h"
#include "test_zip.h"

using namespace motion;

TEST_CASE("npz writer round-trips arrays through the zip reader", "[npz][zip]") {
  bipo_test::ScopedTempDir dir("npz_write");
  NpzWriter w;
  const DoubleArray a({2, 3}, {1, 2, 3, 4, 5, 6.5});
  const IntArray b({4}, {-1, 0, 7, 1LL << 40});
  w.add("a", a);
  w.add("b", b);
  w.add("fps", DoubleArray(Shape{}, {60.0}));
  w.write(dir / "x.npz");
  const auto arrays = read_npz(dir / "x.npz");  // the reader checks every CRC-32
  REQUIRE(arrays.size() == 3);
  CHECK(arrays[0].first == "a");
  CHECK(arrays[0].second.dtype == DType::kF64);
  CHECK(arrays[0].second.to<double>().shape == a.shape);
  CHECK(arrays[0].second.to<double>().data == a.data);
  CHECK(arrays[1].first == "b");
  CHECK(arrays[1].second.to<int64_t>().data == b.data);
  CHECK(arrays[2].first == "fps");
  CHECK(arrays[2].second.shape.empty());
  // The same arrays give the same bytes (fixed entry dates).
  CHECK(w.encode() == read_file(dir / "x.npz"));
}

TEST_CASE("npz writer strings are NumPy's 0-d unicode arrays", "[npz][zip]") {
  NpzWriter w;
  w.add_string("gender", "male");
  w.add_string("empty", "");
  const ZipReader zip(w.encode(), "'mem.npz'");
  REQUIRE(zip.entries().size() == 2);
  CHECK(zip.entries()[0].name == "gender.npy");
  CHECK(zip.read("gender.npy") == test_zip::npy_unicode("male"));
  const auto e = zip.read("empty.npy");
  CHECK(std::string(e.begin() + 10, e.begin() + 30).find("'descr': '<U1'") != std::string::npos);
  CHECK(e.size() % 4 == 0);
  CHECK(std::vector<uint8_t>(e.end() - 4, e.end()) == std::vector<uint8_t>{0, 0, 0, 0});
}

TEST_CASE("npz writer rejects bad names and values", "[npz][zip]") {
  NpzWriter w;
  w.add("a", DoubleArray({1}));
  CHECK_THROWS_WITH(w.add("a", DoubleArray({1})), Catch::Contains("array 'a' added twice"));
  CHECK_THROWS_WITH(w.add("", DoubleArray({1})), Catch::Contains("bad array name ''"));
  CHECK_THROWS_WITH(w.add("x/y", DoubleArray({1})), Catch::Contains("bad array name 'x/y'"));
  CHECK_THROWS_WITH(w.add_string("g", "m\xc3\xa4nnlich"),
                    Catch::Contains("array 'g': non-ASCII string"));
  // A failed write leaves no file behind.
  bipo_test::ScopedTempDir dir("npz_write_fail");
  CHECK_THROWS(w.write(dir / "missing/sub/x.npz"));
}

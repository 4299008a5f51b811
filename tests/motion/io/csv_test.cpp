#include "motion/io/csv.h"

#include <fmt/format.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <random>
#include <string>

#include "motion/core/error.h"

using motion::CsvTable;
using motion::parse_csv_table;

namespace {

std::string error_of(const std::string& text) {
  try {
    (void)parse_csv_table(text, "log.csv");
  } catch (const motion::Error& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST_CASE("csv: a training log with gaps, CRLF, spaces and blank lines", "[csv]") {
  const std::string text =
      "iteration,lr,loss, val_loss\r\n"
      "1,1e-3,2.5,nan\r\n"
      "\r\n"
      "2, 0.001 ,-0.25,\r\n"
      "3,1E-03,inf,NaN\n"
      "500,5e-4,0.125,7.75";  // no final newline
  const CsvTable t = parse_csv_table(text, "run/log.csv");
  REQUIRE(t.names == std::vector<std::string>{"iteration", "lr", "loss", "val_loss"});
  REQUIRE(t.rows() == 4);
  CHECK(t.columns[0] == std::vector<double>{1, 2, 3, 500});
  CHECK(t.columns[1][1] == 0.001);
  CHECK(t.columns[1][2] == 1e-3);
  CHECK(t.columns[2][1] == -0.25);
  CHECK(std::isinf(t.columns[2][2]));
  CHECK(std::isnan(t.columns[3][0]));
  CHECK(std::isnan(t.columns[3][1]));
  CHECK(std::isnan(t.columns[3][2]));
  CHECK(t.columns[3][3] == 7.75);
  CHECK(t.column("val_loss") == 3);
  CHECK(t.has("lr"));
  CHECK_FALSE(t.has("val_ar"));
  CHECK(t.source == "run/log.csv");
}

TEST_CASE("csv: a header and no rows is an empty table", "[csv]") {
  const CsvTable t = parse_csv_table("a,b\n\n", "x.csv");
  CHECK(t.names.size() == 2);
  CHECK(t.rows() == 0);
}

TEST_CASE("csv: numbers round-trip exactly through %.17g", "[csv]") {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> mag(-30, 30);
  std::vector<std::vector<double>> cols(5);
  std::string text = "c0,c1,c2,c3,c4\n";
  for (int r = 0; r < 200; ++r) {
    for (int c = 0; c < 5; ++c) {
      const double v = (rng() & 1 ? -1 : 1) * std::pow(10.0, mag(rng)) * std::uniform_real_distribution<double>(1, 10)(rng);
      cols[c].push_back(v);
      text += fmt::format("{:.17g}{}", v, c + 1 < 5 ? "," : "\n");
    }
  }
  const CsvTable t = parse_csv_table(text, "gen.csv");
  REQUIRE(t.rows() == 200);
  for (int c = 0; c < 5; ++c) CHECK(t.columns[c] == cols[c]);
}

TEST_CASE("csv: bad input names the file, the line and what was expected", "[csv]") {
  CHECK(error_of("") == "log.csv: empty: expected a header line of column names");
  CHECK(error_of("\n\n  \n") == "log.csv: empty: expected a header line of column names");
  CHECK(error_of("a,b\n1,2\n3\n") == "log.csv: line 3: 1 fields, expected 2 as in the header");
  CHECK(error_of("a,b\n1,2,3\n") == "log.csv: line 2: 3 fields, expected 2 as in the header");
  CHECK(error_of("a,b\n1,2\n\n4,abc\n") == "log.csv: line 4, column 'b': expected a number, got 'abc'");
  CHECK(error_of("a,b\n1,2.5x\n") == "log.csv: line 2, column 'b': expected a number, got '2.5x'");
  CHECK(error_of("a,b\n0x1p3,2\n") == "log.csv: line 2, column 'a': expected a number, got '0x1p3'");
  CHECK(error_of("a,,c\n") == "log.csv: line 1 (the header): column 2 has no name");
  CHECK(error_of("a,b,a\n") == "log.csv: line 1 (the header): column 'a' appears twice");
  CHECK(error_of(std::string("a,b\n1,\x01\x02\n", 9)) ==
        "log.csv: line 2, column 'b': expected a number, got '\\x01\\x02'");
  CHECK(error_of(std::string("a\n1\0\n", 5)) == "log.csv: line 2: a NUL byte: this is not a text CSV file");
  const CsvTable t = parse_csv_table("x,y\n1,2\n", "t.csv");
  try {
    (void)t.column("z");
    FAIL("no error");
  } catch (const motion::Error& e) {
    CHECK(std::string(e.what()) == "t.csv: no column 'z' (it has: x, y)");
  }
}

TEST_CASE("csv: a file that is not there names its path", "[csv]") {
  try {
    (void)motion::read_csv_table("/nonexistent/dir/log.csv");
    FAIL("no error");
  } catch (const motion::Error& e) {
    CHECK_THAT(std::string(e.what()), Catch::Contains("/nonexistent/dir/log.csv"));
  }
}

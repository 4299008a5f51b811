// libFuzzer target for the numeric CSV reader (motion-plot's input): any input either parses or
// throws motion::Error, and what parses survives a write/parse round trip unchanged.
#include <fmt/format.h>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "motion/core/error.h"
#include "motion/io/csv.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  motion::CsvTable t;
  try {
    t = motion::parse_csv_table(std::string_view(reinterpret_cast<const char*>(data), size), "fuzz");
  } catch (const motion::Error&) {
    return 0;
  }
  for (const auto& c : t.columns)
    if (c.size() != t.rows()) __builtin_trap();
  std::string text;
  for (size_t c = 0; c < t.names.size(); ++c) text += t.names[c] + (c + 1 < t.names.size() ? "," : "\n");
  for (size_t r = 0; r < t.rows(); ++r)
    for (size_t c = 0; c < t.names.size(); ++c) {
      const double v = t.columns[c][r];
      text += std::isnan(v) ? std::string("nan") : fmt::format("{:.17g}", v);
      text += c + 1 < t.names.size() ? "," : "\n";
    }
  const auto u = motion::parse_csv_table(text, "rewritten");
  if (u.names != t.names || u.rows() != t.rows()) __builtin_trap();
  for (size_t c = 0; c < t.names.size(); ++c)
    for (size_t r = 0; r < t.rows(); ++r) {
      const double a = t.columns[c][r], b = u.columns[c][r];
      if (!(a == b || (std::isnan(a) && std::isnan(b)))) __builtin_trap();
    }
  return 0;
}

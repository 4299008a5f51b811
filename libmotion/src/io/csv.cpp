#include "motion/io/csv.h"

#include <fmt/format.h>

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <unordered_set>

#include "motion/core/error.h"
#include "motion/io/file.h"

namespace motion {

namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

// Splits one line at commas into trimmed fields.
void split_fields(std::string_view line, std::vector<std::string_view>& out) {
  out.clear();
  size_t start = 0;
  for (;;) {
    const size_t comma = line.find(',', start);
    if (comma == std::string_view::npos) {
      out.push_back(trim(line.substr(start)));
      return;
    }
    out.push_back(trim(line.substr(start, comma - start)));
    start = comma + 1;
  }
}

bool is_nan_word(std::string_view f) {
  if (f.size() != 3) return false;
  auto lower = [](char c) { return static_cast<char>(c >= 'A' && c <= 'Z' ? c - 'A' + 'a' : c); };
  return lower(f[0]) == 'n' && lower(f[1]) == 'a' && lower(f[2]) == 'n';
}

std::string printable(std::string_view f) {
  std::string s;
  for (char c : f.substr(0, 40)) {
    const auto u = static_cast<unsigned char>(c);
    s += u >= 0x20 && u < 0x7f ? std::string(1, c) : fmt::format("\\x{:02x}", u);
  }
  if (f.size() > 40) s += "...";
  return s;
}

}  // namespace

size_t CsvTable::column(const std::string& name) const {
  for (size_t i = 0; i < names.size(); ++i)
    if (names[i] == name) return i;
  throw Error(fmt::format("{}: no column '{}' (it has: {})", source, name, fmt::join(names, ", ")));
}

bool CsvTable::has(const std::string& name) const {
  for (const auto& n : names)
    if (n == name) return true;
  return false;
}

CsvTable parse_csv_table(std::string_view text, const std::string& source) {
  CsvTable t;
  t.source = source;
  std::vector<std::string_view> fields;
  std::string number;
  size_t pos = 0, line_no = 0;
  bool header = true;
  while (pos < text.size()) {
    size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    const std::string_view line = text.substr(pos, end - pos);
    pos = end + 1;
    ++line_no;
    if (trim(line).empty()) continue;
    if (line.find('\0') != std::string_view::npos)
      throw Error(fmt::format("{}: line {}: a NUL byte: this is not a text CSV file", source, line_no));
    split_fields(line, fields);
    if (header) {
      std::unordered_set<std::string_view> seen;
      for (size_t c = 0; c < fields.size(); ++c) {
        if (fields[c].empty())
          throw Error(fmt::format("{}: line {} (the header): column {} has no name", source, line_no, c + 1));
        if (!seen.insert(fields[c]).second)
          throw Error(fmt::format("{}: line {} (the header): column '{}' appears twice", source, line_no,
                                  printable(fields[c])));
        t.names.emplace_back(fields[c]);
      }
      t.columns.resize(t.names.size());
      header = false;
      continue;
    }
    if (fields.size() != t.names.size())
      throw Error(fmt::format("{}: line {}: {} fields, expected {} as in the header", source, line_no, fields.size(),
                              t.names.size()));
    for (size_t c = 0; c < fields.size(); ++c) {
      const std::string_view f = fields[c];
      double v;
      if (f.empty() || is_nan_word(f)) {
        v = std::nan("");
      } else {
        number.assign(f.data(), f.size());
        char* stop = nullptr;
        errno = 0;
        v = std::strtod(number.c_str(), &stop);
        // strtod also reads hexadecimal floats and "infinity"; a partial read is an error, and
        // an overflow (ERANGE with +-HUGE_VAL) is kept as the infinity it is.
        if (stop != number.c_str() + number.size() || number.find_first_of("xX") != std::string::npos)
          throw Error(fmt::format("{}: line {}, column '{}': expected a number, got '{}'", source, line_no,
                                  t.names[c], printable(f)));
      }
      t.columns[c].push_back(v);
    }
  }
  if (header) throw Error(fmt::format("{}: empty: expected a header line of column names", source));
  return t;
}

CsvTable read_csv_table(const std::string& path) {
  const auto bytes = read_file(path);
  return parse_csv_table(std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()),
                         is_std_stream(path) ? std::string("<stdin>") : path);
}

}  // namespace motion

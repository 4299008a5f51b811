// Numeric CSV tables: the training logs (log.csv) of motion-train-vq, motion-train-bipo and
// motion-train-eval, and any other table of numbers with a header line.
//
// The format read: a header line of comma-separated column names, then one line per row with
// exactly as many fields. A field is a decimal number as strtod reads it ("1e-3", "-0.25",
// "inf"), "nan" in any case, or empty; the last two are NaN (a value that row does not have,
// such as a validation column between evaluations). Spaces around a field are ignored, lines may
// end in CRLF, and blank lines are skipped. There is no quoting: a name or field with a comma
// is not representable.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

namespace motion {

struct CsvTable {
  std::string source;                         // the file it came from, for messages
  std::vector<std::string> names;             // the header, in order; unique and non-empty
  std::vector<std::vector<double>> columns;   // columns[c][row]; every column has rows() values

  size_t rows() const { return columns.empty() ? 0 : columns.front().size(); }
  // Index of column `name`; throws motion::Error naming the source and the columns it has.
  size_t column(const std::string& name) const;
  bool has(const std::string& name) const;
};

// Parses `text`; `source` names it in errors. Throws motion::Error with the source, the line
// number and the expected against the actual value: a missing or empty header, a duplicated
// column name, a row with another number of fields than the header, a field that is not a
// number.
CsvTable parse_csv_table(std::string_view text, const std::string& source);

// Reads and parses a file ("-" = stdin).
CsvTable read_csv_table(const std::string& path);

}  // namespace motion

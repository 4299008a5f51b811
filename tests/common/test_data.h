// Where tests find the shared golden data, and how they report its absence.
#pragma once

#include <string>

namespace bipo_test {

// $BIPO_TEST_DATA if set, else the configured default (../shared/data beside the clone).
std::string data_dir();
// data_dir()/rel. If that path does not exist, the test is reported as skipped: it prints
// "SKIPPED: ..." and exits with code 77, which CTest's SKIP_RETURN_CODE turns into "Skipped".
std::string data_path(const std::string& rel);
[[noreturn]] void skip(const std::string& why);

std::string source_dir();  // the repository root
std::string binary_dir();  // the build folder
// A fresh, empty folder for this test under the build folder's tmp/.
std::string temp_dir(const std::string& name);

// A fresh folder of this process only (tmp/<name>_<pid>: test cases of one binary run as
// parallel CTest processes), removed when it goes out of scope.
struct ScopedTempDir {
  std::string path;
  explicit ScopedTempDir(const std::string& name);
  ~ScopedTempDir();
  ScopedTempDir(const ScopedTempDir&) = delete;
  ScopedTempDir& operator=(const ScopedTempDir&) = delete;
  std::string operator/(const std::string& rel) const { return path + "/" + rel; }
};

}  // namespace bipo_test

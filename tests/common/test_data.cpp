#include "test_data.h"

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <system_error>

#include <unistd.h>

namespace bipo_test {

std::string data_dir() {
  if (const char* env = std::getenv("BIPO_TEST_DATA"); env && *env) return env;
  return BIPO_TEST_DATA_DEFAULT;
}

void skip(const std::string& why) {
  std::fprintf(stderr, "SKIPPED: %s\n", why.c_str());
  std::fflush(stderr);
  std::_Exit(77);
}

std::string data_path(const std::string& rel) {
  const std::string p = data_dir() + "/" + rel;
  if (!std::filesystem::exists(p))
    skip("test data '" + p + "' is absent (set BIPO_TEST_DATA to the shared data folder)");
  return p;
}

std::string source_dir() { return BIPO_SOURCE_DIR; }
std::string binary_dir() { return BIPO_BINARY_DIR; }

std::string temp_dir(const std::string& name) {
  const auto p = std::filesystem::path(BIPO_BINARY_DIR) / "tmp" / name;
  std::filesystem::remove_all(p);
  std::filesystem::create_directories(p);
  return p.string();
}

ScopedTempDir::ScopedTempDir(const std::string& name)
    : path(temp_dir(name + "_" + std::to_string(::getpid()))) {}

ScopedTempDir::~ScopedTempDir() {
  std::error_code ec;  // never throw from a destructor
  std::filesystem::remove_all(path, ec);
}

}  // namespace bipo_test

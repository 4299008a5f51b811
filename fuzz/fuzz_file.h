// For targets whose parser takes a path: writes the fuzz input to one temporary file per process
// with the extension the parser expects, and returns its path. The file lives in /dev/shm when
// there is one: rewriting a file on ext4 flushes it to disk on close (the "replace by truncate"
// heuristic), which made these targets 40 times slower. It is removed at exit.
#pragma once

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

namespace fuzz {

inline std::string temp_path(const char* ext) {
  const char* dir = std::getenv("TMPDIR");
  const std::string d = access("/dev/shm", W_OK) == 0 ? "/dev/shm" : dir && *dir ? dir : "/tmp";
  return d + "/bipo_fuzz_" + std::to_string(getpid()) + ext;
}

struct TempFile {
  std::string path;
  ~TempFile() { std::remove(path.c_str()); }
};

// Overwrites the file with data[0, size) and returns its path.
inline const std::string& write_temp(const uint8_t* data, size_t size, const char* ext) {
  static const TempFile file{temp_path(ext)};
  std::FILE* f = std::fopen(file.path.c_str(), "wb");
  if (!f) std::abort();
  if (size && std::fwrite(data, 1, size, f) != size) std::abort();
  std::fclose(f);
  return file.path;
}

}  // namespace fuzz

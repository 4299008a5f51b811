// File helpers: whole-file reads, atomic writes, standard streams.
#pragma once

#include <cstdint>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

namespace motion {

// True for "-" or "": the standard stream.
inline bool is_std_stream(const std::string& path) { return path.empty() || path == "-"; }

// Reads a whole file ("-" = stdin) into memory. Throws motion::Error naming the path.
std::vector<uint8_t> read_file(const std::string& path);

// Writes `path` through a temporary file in the same folder that is renamed over `path` on
// commit(). If the object is destroyed without commit() (an exception, an early return), the
// temporary file is removed and `path` is left as it was. "-" writes straight to stdout, and an
// existing device or FIFO (/dev/null, a named pipe) is written in place.
class AtomicFile {
 public:
  explicit AtomicFile(const std::string& path, bool binary = true);
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  std::ostream& stream();
  const std::string& path() const { return path_; }
  // Flushes, checks for write errors, and renames the temporary file over the target.
  void commit();

 private:
  std::string path_;
  std::string tmp_path_;
  std::unique_ptr<std::ofstream> file_;
  bool committed_ = false;
  bool direct_ = false;  // a device or FIFO: written in place, never renamed over
};

// Convenience: atomically writes `bytes` to `path` ("-" = stdout).
void write_file_atomic(const std::string& path, const void* data, size_t size);

// Lower-case extension with the dot (".npy"), or "" when there is none.
std::string file_extension(const std::string& path);

}  // namespace motion

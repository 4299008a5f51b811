// A read-only ZIP archive reader for the containers we meet: PyTorch's torch.save() files and
// NumPy's .npz files. Supports stored and deflate entries, ZIP64 sizes and offsets, and checks
// every entry's CRC-32. Encrypted, multi-disk and other compression methods are rejected.
//
// Every malformed input (truncated archive, out-of-range offsets, bad local headers, corrupt
// deflate data, CRC or size mismatches) throws motion::Error naming the archive and the entry;
// nothing in here trusts a length read from the file.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "motion/io/npy.h"

namespace motion {

struct ZipEntry {
  std::string name;          // path inside the archive, '/' separated
  uint16_t method = 0;       // 0 stored, 8 deflate
  uint32_t crc32 = 0;
  uint64_t compressed_size = 0;
  uint64_t size = 0;         // uncompressed bytes
  uint64_t header_offset = 0;  // of the local file header
};

class ZipReader {
 public:
  // Reads the whole file into memory. Throws motion::Error("'<path>': ...").
  static ZipReader open(const std::string& path);
  // Parses an archive image held in memory; `what` names it in errors ("'x.pth'").
  ZipReader(std::vector<uint8_t> bytes, std::string what);

  const std::vector<ZipEntry>& entries() const { return entries_; }
  const std::string& what() const { return what_; }
  // nullptr when there is no entry of that name.
  const ZipEntry* find(const std::string& name) const;
  // The uncompressed contents, CRC checked. Throws if `name` is missing.
  std::vector<uint8_t> read(const std::string& name) const;
  std::vector<uint8_t> read(const ZipEntry& e) const;

 private:
  std::vector<uint8_t> bytes_;
  std::string what_;
  std::vector<ZipEntry> entries_;
};

// Reads every array of a NumPy .npz archive (np.savez / np.savez_compressed), keyed by name
// without the ".npy" suffix, in archive order.
std::vector<std::pair<std::string, NpyArray>> read_npz(const std::string& path);

}  // namespace motion

// Writing NumPy .npz archives (what np.savez writes: a ZIP of stored "<key>.npy" entries), so
// that exported files load with np.load() and with motion::read_npz.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "motion/core/array.h"

namespace motion {

class NpzWriter {
 public:
  // Adds array `key` (stored as "<key>.npy"). Throws motion::Error on an empty or duplicate
  // key, or one holding '/' or a NUL.
  void add(const std::string& key, const NpyArray& a);
  template <typename T>
  void add(const std::string& key, const Array<T>& a) {
    add(key, make_npy(a));
  }
  // A 0-d unicode array, as np.array('male') ('<U4', UTF-32). ASCII only; throws otherwise.
  void add_string(const std::string& key, const std::string& value);

  // The archive image: stored (uncompressed) entries with CRC-32, no ZIP64 (throws past 4 GiB).
  std::vector<uint8_t> encode() const;
  // Writes the archive atomically (temporary file + rename); "-" writes to stdout.
  void write(const std::string& path) const;

  const std::vector<std::pair<std::string, std::vector<uint8_t>>>& entries() const {
    return entries_;
  }

 private:
  void add_image(const std::string& key, std::vector<uint8_t> npy);
  std::vector<std::pair<std::string, std::vector<uint8_t>>> entries_;  // (file name, .npy image)
};

}  // namespace motion

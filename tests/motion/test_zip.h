// A tiny stored-entry ZIP / .npz writer so that tests make their own archives.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "motion/io/file.h"
#include "motion/io/npy.h"

namespace test_zip {

inline uint32_t crc32(const std::vector<uint8_t>& d) {
  uint32_t c = 0xFFFFFFFFu;
  for (uint8_t b : d) {
    c ^= b;
    for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xEDB88320u & (0u - (c & 1u)));
  }
  return ~c;
}
inline void put16(std::vector<uint8_t>& o, uint32_t v) { o.push_back(v & 0xff), o.push_back((v >> 8) & 0xff); }
inline void put32(std::vector<uint8_t>& o, uint32_t v) { put16(o, v & 0xffff), put16(o, v >> 16); }

// The archive image (stored entries, no compression).
inline std::vector<uint8_t> zip_image(const std::vector<std::pair<std::string, std::vector<uint8_t>>>& entries) {
  std::vector<uint8_t> out, central;
  for (const auto& [name, data] : entries) {
    const uint32_t offset = static_cast<uint32_t>(out.size()), crc = crc32(data), n = static_cast<uint32_t>(data.size());
    put32(out, 0x04034b50), put16(out, 20), put16(out, 0), put16(out, 0), put16(out, 0), put16(out, 0);
    put32(out, crc), put32(out, n), put32(out, n), put16(out, static_cast<uint32_t>(name.size())), put16(out, 0);
    out.insert(out.end(), name.begin(), name.end());
    out.insert(out.end(), data.begin(), data.end());
    put32(central, 0x02014b50), put16(central, 20), put16(central, 20), put16(central, 0), put16(central, 0);
    put16(central, 0), put16(central, 0), put32(central, crc), put32(central, n), put32(central, n);
    put16(central, static_cast<uint32_t>(name.size())), put16(central, 0), put16(central, 0), put16(central, 0);
    put16(central, 0), put32(central, 0), put32(central, offset);
    central.insert(central.end(), name.begin(), name.end());
  }
  const uint32_t cd_offset = static_cast<uint32_t>(out.size());
  out.insert(out.end(), central.begin(), central.end());
  put32(out, 0x06054b50), put16(out, 0), put16(out, 0), put16(out, static_cast<uint32_t>(entries.size()));
  put16(out, static_cast<uint32_t>(entries.size())), put32(out, static_cast<uint32_t>(central.size()));
  put32(out, cd_offset), put16(out, 0);
  return out;
}

inline void write_zip(const std::string& path, const std::vector<std::pair<std::string, std::vector<uint8_t>>>& entries) {
  const std::vector<uint8_t> out = zip_image(entries);
  motion::write_file_atomic(path, out.data(), out.size());
}

// An .npz: each entry gets the ".npy" suffix.
inline void write_npz(const std::string& path, std::vector<std::pair<std::string, std::vector<uint8_t>>> entries) {
  for (auto& e : entries) e.first += ".npy";
  write_zip(path, entries);
}

template <typename T>
std::vector<uint8_t> npy(const motion::Array<T>& a) { return motion::encode_npy(motion::make_npy(a)); }

// NumPy's image of np.array('male'): a 0-d '<U4' array (UTF-32).
inline std::vector<uint8_t> npy_unicode(const std::string& s) {
  std::string h = "{'descr': '<U" + std::to_string(s.size()) + "', 'fortran_order': False, 'shape': (), }";
  while ((10 + h.size() + 1) % 64) h.push_back(' ');
  h.push_back('\n');
  std::vector<uint8_t> out = {0x93, 'N', 'U', 'M', 'P', 'Y', 1, 0};
  put16(out, static_cast<uint32_t>(h.size()));
  out.insert(out.end(), h.begin(), h.end());
  for (char c : s) put32(out, static_cast<uint8_t>(c));
  return out;
}

}  // namespace test_zip

#include "motion/io/npz_write.h"

#include <fmt/format.h>
#include <zlib.h>

#include <limits>

#include "motion/core/error.h"
#include "motion/io/file.h"
#include "motion/io/npy.h"

namespace motion {
namespace {

void put16(std::vector<uint8_t>& o, uint32_t v) {
  o.push_back(static_cast<uint8_t>(v & 0xff));
  o.push_back(static_cast<uint8_t>((v >> 8) & 0xff));
}
void put32(std::vector<uint8_t>& o, uint32_t v) {
  put16(o, v & 0xffff);
  put16(o, v >> 16);
}

uint32_t crc_of(const std::vector<uint8_t>& d) {
  uLong crc = crc32(0L, Z_NULL, 0);
  size_t off = 0;
  while (off < d.size()) {
    const size_t n = std::min<size_t>(d.size() - off, std::numeric_limits<uInt>::max());
    crc = crc32(crc, d.data() + off, static_cast<uInt>(n));
    off += n;
  }
  return static_cast<uint32_t>(crc);
}

// DOS date/time of 1980-01-01 00:00, what np.savez's zipfile writes for a fixed date; it keeps
// the archive bytes a pure function of the arrays.
constexpr uint16_t kDosTime = 0, kDosDate = (0 << 9) | (1 << 5) | 1;

}  // namespace

void NpzWriter::add_image(const std::string& key, std::vector<uint8_t> npy) {
  if (key.empty() || key.find('/') != std::string::npos || key.find('\0') != std::string::npos)
    throw Error(
        fmt::format("npz: bad array name '{}' (expected a non-empty name without '/')", key));
  const std::string name = key + ".npy";
  for (const auto& e : entries_)
    if (e.first == name) throw Error(fmt::format("npz: array '{}' added twice", key));
  entries_.emplace_back(name, std::move(npy));
}

void NpzWriter::add(const std::string& key, const NpyArray& a) { add_image(key, encode_npy(a)); }

void NpzWriter::add_string(const std::string& key, const std::string& value) {
  for (unsigned char c : value)
    if (c >= 128) throw Error(fmt::format("npz: array '{}': non-ASCII string '{}'", key, value));
  // NumPy stores np.array('') as '<U1' holding one NUL.
  const size_t n = std::max<size_t>(1, value.size());
  std::string h = fmt::format("{{'descr': '<U{}', 'fortran_order': False, 'shape': (), }}", n);
  while ((10 + h.size() + 1) % 64 != 0) h.push_back(' ');
  h.push_back('\n');
  std::vector<uint8_t> img = {0x93, 'N', 'U', 'M', 'P', 'Y', 1, 0};
  put16(img, static_cast<uint32_t>(h.size()));
  img.insert(img.end(), h.begin(), h.end());
  for (size_t i = 0; i < n; ++i) put32(img, i < value.size() ? static_cast<uint8_t>(value[i]) : 0);
  add_image(key, std::move(img));
}

std::vector<uint8_t> NpzWriter::encode() const {
  std::vector<uint8_t> out, central;
  constexpr uint64_t kMax = std::numeric_limits<uint32_t>::max();
  for (const auto& [name, data] : entries_) {
    if (data.size() >= kMax || out.size() >= kMax)
      throw Error(
          fmt::format("npz: entry '{}' ({} bytes at offset {}) needs ZIP64, which is not written",
                      name, data.size(), out.size()));
    const uint32_t offset = static_cast<uint32_t>(out.size()), crc = crc_of(data);
    const uint32_t n = static_cast<uint32_t>(data.size());
    put32(out, 0x04034b50);
    put16(out, 20), put16(out, 0), put16(out, 0), put16(out, kDosTime), put16(out, kDosDate);
    put32(out, crc), put32(out, n), put32(out, n);
    put16(out, static_cast<uint32_t>(name.size())), put16(out, 0);
    out.insert(out.end(), name.begin(), name.end());
    out.insert(out.end(), data.begin(), data.end());
    put32(central, 0x02014b50);
    put16(central, 20), put16(central, 20), put16(central, 0), put16(central, 0);
    put16(central, kDosTime), put16(central, kDosDate);
    put32(central, crc), put32(central, n), put32(central, n);
    put16(central, static_cast<uint32_t>(name.size())), put16(central, 0), put16(central, 0);
    put16(central, 0), put16(central, 0), put32(central, 0), put32(central, offset);
    central.insert(central.end(), name.begin(), name.end());
  }
  if (out.size() >= kMax || entries_.size() >= 0xffff)
    throw Error(fmt::format("npz: {} entries, {} bytes need ZIP64, which is not written",
                            entries_.size(), out.size()));
  const uint32_t cd_offset = static_cast<uint32_t>(out.size());
  out.insert(out.end(), central.begin(), central.end());
  put32(out, 0x06054b50);
  put16(out, 0), put16(out, 0);
  put16(out, static_cast<uint32_t>(entries_.size())),
      put16(out, static_cast<uint32_t>(entries_.size()));
  put32(out, static_cast<uint32_t>(central.size())), put32(out, cd_offset), put16(out, 0);
  return out;
}

void NpzWriter::write(const std::string& path) const {
  const std::vector<uint8_t> img = encode();
  write_file_atomic(path, img.data(), img.size());
}

}  // namespace motion

#include "motion/io/zip.h"

#include <fmt/format.h>
#include <zlib.h>

#include <algorithm>
#include <cstring>
#include <limits>

#include "motion/core/error.h"
#include "motion/io/file.h"

namespace motion {
namespace {

constexpr uint32_t kEocdSig = 0x06054b50;
constexpr uint32_t kZip64EocdSig = 0x06064b50;
constexpr uint32_t kZip64LocatorSig = 0x07064b50;
constexpr uint32_t kCentralSig = 0x02014b50;
constexpr uint32_t kLocalSig = 0x04034b50;
constexpr size_t kEocdSize = 22;
constexpr size_t kCentralSize = 46;
constexpr size_t kLocalSize = 30;
// Deflate cannot expand data by more than about 1032:1; a larger claim is a corrupt header
// and would otherwise let a tiny file ask for a huge allocation.
constexpr uint64_t kMaxDeflateRatio = 1032;

// Bounds-checked little-endian reads from the archive image.
class Cursor {
 public:
  Cursor(const std::vector<uint8_t>& b, const std::string& what) : b_(b), what_(what) {}
  void need(uint64_t off, uint64_t n, const char* thing) const {
    if (off > b_.size() || n > b_.size() - off)
      throw Error(fmt::format("{}: truncated archive: {} at offset {} needs {} bytes, file has {}",
                              what_, thing, off, n, b_.size()));
  }
  uint16_t u16(uint64_t off) const {
    need(off, 2, "field");
    return static_cast<uint16_t>(b_[off] | (b_[off + 1] << 8));
  }
  uint32_t u32(uint64_t off) const {
    need(off, 4, "field");
    return static_cast<uint32_t>(b_[off]) | (static_cast<uint32_t>(b_[off + 1]) << 8) |
           (static_cast<uint32_t>(b_[off + 2]) << 16) | (static_cast<uint32_t>(b_[off + 3]) << 24);
  }
  uint64_t u64(uint64_t off) const {
    return static_cast<uint64_t>(u32(off)) | (static_cast<uint64_t>(u32(off + 4)) << 32);
  }

 private:
  const std::vector<uint8_t>& b_;
  const std::string& what_;
};

}  // namespace

ZipReader ZipReader::open(const std::string& path) {
  return ZipReader(read_file(path), fmt::format("'{}'", path));
}

ZipReader::ZipReader(std::vector<uint8_t> bytes, std::string what)
    : bytes_(std::move(bytes)), what_(std::move(what)) {
  const Cursor c(bytes_, what_);
  if (bytes_.size() < kEocdSize)
    throw Error(fmt::format("{}: not a zip archive ({} bytes, no end of central directory)", what_,
                            bytes_.size()));
  // The end-of-central-directory record sits in the last 22 + 65535 (comment) bytes.
  uint64_t eocd = std::numeric_limits<uint64_t>::max();
  const uint64_t lowest = bytes_.size() > kEocdSize + 65535 ? bytes_.size() - kEocdSize - 65535 : 0;
  for (uint64_t p = bytes_.size() - kEocdSize + 1; p-- > lowest;) {
    if (c.u32(p) == kEocdSig && p + kEocdSize + c.u16(p + 20) <= bytes_.size()) {
      eocd = p;
      break;
    }
  }
  if (eocd == std::numeric_limits<uint64_t>::max())
    throw Error(what_ + ": not a zip archive (no end of central directory record)");
  if (c.u16(eocd + 4) != 0 || c.u16(eocd + 6) != 0)
    throw Error(what_ + ": multi-disk zip archives are not supported");
  uint64_t n_entries = c.u16(eocd + 10);
  uint64_t cd_size = c.u32(eocd + 12);
  uint64_t cd_offset = c.u32(eocd + 16);
  if (n_entries == 0xFFFF || cd_size == 0xFFFFFFFF || cd_offset == 0xFFFFFFFF) {
    if (eocd < 20 || c.u32(eocd - 20) != kZip64LocatorSig)
      throw Error(what_ + ": zip64 sizes without a zip64 end-of-central-directory locator");
    const uint64_t z = c.u64(eocd - 20 + 8);
    c.need(z, 56, "zip64 end of central directory");
    if (c.u32(z) != kZip64EocdSig)
      throw Error(fmt::format("{}: bad zip64 end-of-central-directory signature at offset {}",
                              what_, z));
    n_entries = c.u64(z + 32);
    cd_size = c.u64(z + 40);
    cd_offset = c.u64(z + 48);
  }
  c.need(cd_offset, cd_size, "central directory");
  // Each central record is at least 46 bytes: a cheap bound before reserving.
  if (n_entries > cd_size / kCentralSize)
    throw Error(fmt::format("{}: central directory of {} bytes cannot hold {} entries", what_,
                            cd_size, n_entries));
  entries_.reserve(n_entries);
  uint64_t p = cd_offset;
  const uint64_t cd_end = cd_offset + cd_size;
  for (uint64_t i = 0; i < n_entries; ++i) {
    if (p + kCentralSize > cd_end || c.u32(p) != kCentralSig)
      throw Error(fmt::format("{}: bad central directory entry {} at offset {}", what_, i, p));
    ZipEntry e;
    const uint16_t flags = c.u16(p + 8);
    e.method = c.u16(p + 10);
    e.crc32 = c.u32(p + 16);
    e.compressed_size = c.u32(p + 20);
    e.size = c.u32(p + 24);
    const uint16_t name_len = c.u16(p + 28), extra_len = c.u16(p + 30), comment_len = c.u16(p + 32);
    e.header_offset = c.u32(p + 42);
    const uint64_t rec_end = p + kCentralSize + name_len + extra_len + comment_len;
    if (rec_end > cd_end)
      throw Error(fmt::format("{}: central directory entry {} runs past the directory", what_, i));
    e.name.assign(reinterpret_cast<const char*>(bytes_.data() + p + kCentralSize), name_len);
    // ZIP64 extended information: only the fields whose 32-bit value is saturated are present.
    uint64_t x = p + kCentralSize + name_len;
    const uint64_t x_end = x + extra_len;
    while (x + 4 <= x_end) {
      const uint16_t id = c.u16(x), len = c.u16(x + 2);
      if (x + 4 + len > x_end)
        throw Error(fmt::format("{}: entry '{}': extra field runs past its record", what_, e.name));
      if (id == 0x0001) {
        uint64_t f = x + 4;
        auto take = [&](uint64_t& v) {
          if (v != 0xFFFFFFFF) return;
          if (f + 8 > x + 4 + len)
            throw Error(fmt::format("{}: entry '{}': short zip64 extra field", what_, e.name));
          v = c.u64(f);
          f += 8;
        };
        take(e.size);
        take(e.compressed_size);
        take(e.header_offset);
      }
      x += 4 + len;
    }
    if (flags & 0x1)
      throw Error(fmt::format("{}: entry '{}' is encrypted (not supported)", what_, e.name));
    if (e.method != 0 && e.method != 8)
      throw Error(fmt::format("{}: entry '{}': compression method {} is not supported (only "
                              "stored and deflate)",
                              what_, e.name, e.method));
    entries_.push_back(std::move(e));
    p = rec_end;
  }
}

const ZipEntry* ZipReader::find(const std::string& name) const {
  for (const auto& e : entries_)
    if (e.name == name) return &e;
  return nullptr;
}

std::vector<uint8_t> ZipReader::read(const std::string& name) const {
  const ZipEntry* e = find(name);
  if (!e) throw Error(fmt::format("{}: no entry '{}' in the archive", what_, name));
  return read(*e);
}

std::vector<uint8_t> ZipReader::read(const ZipEntry& e) const {
  const Cursor c(bytes_, what_);
  const std::string ctx = fmt::format("{}: entry '{}'", what_, e.name);
  c.need(e.header_offset, kLocalSize, "local file header");
  if (c.u32(e.header_offset) != kLocalSig)
    throw Error(fmt::format("{}: bad local header signature at offset {}", ctx, e.header_offset));
  // The local header's own name/extra lengths decide where the data starts (PyTorch pads the
  // extra field to align tensor data to 64 bytes).
  const uint64_t data =
      e.header_offset + kLocalSize + c.u16(e.header_offset + 26) + c.u16(e.header_offset + 28);
  if (data > bytes_.size() || e.compressed_size > bytes_.size() - data)
    throw Error(fmt::format("{}: {} bytes of data at offset {} run past the end of the file ({} "
                            "bytes)",
                            ctx, e.compressed_size, data, bytes_.size()));
  const uint8_t* src = bytes_.data() + data;
  std::vector<uint8_t> out;
  if (e.method == 0) {
    if (e.compressed_size != e.size)
      throw Error(fmt::format("{}: stored entry with compressed size {} != size {}", ctx,
                              e.compressed_size, e.size));
    out.assign(src, src + e.size);
  } else {
    if (e.size > e.compressed_size * kMaxDeflateRatio + 1024)
      throw Error(fmt::format("{}: claims {} bytes from {} deflated bytes (corrupt header)", ctx,
                              e.size, e.compressed_size));
    out.resize(e.size);
    z_stream zs{};
    if (inflateInit2(&zs, -MAX_WBITS) != Z_OK) throw Error(ctx + ": inflateInit failed");
    uint64_t in_left = e.compressed_size, out_left = e.size;
    zs.next_in = const_cast<Bytef*>(src);
    Bytef dummy = 0;  // zlib rejects a null next_out even when there is nothing to write
    Bytef* const out_begin = out.empty() ? &dummy : out.data();
    zs.next_out = out_begin;
    int rc = Z_OK;
    for (;;) {
      // zlib counts in uInt: feed and drain at most 1 GiB at a time.
      if (zs.avail_in == 0 && in_left > 0) {
        zs.avail_in = static_cast<uInt>(std::min<uint64_t>(in_left, 1u << 30));
        in_left -= zs.avail_in;
      }
      if (zs.avail_out == 0 && out_left > 0) {
        zs.avail_out = static_cast<uInt>(std::min<uint64_t>(out_left, 1u << 30));
        out_left -= zs.avail_out;
      }
      rc = inflate(&zs, Z_NO_FLUSH);
      if (rc != Z_OK) break;
    }
    const uint64_t produced = static_cast<uint64_t>(zs.next_out - out_begin);
    const std::string msg = zs.msg ? zs.msg : "";
    inflateEnd(&zs);
    if (rc != Z_STREAM_END) {
      std::string why = msg;
      if (why.empty())
        why = produced == e.size ? "more data than the header says" : "data ends early";
      throw Error(fmt::format("{}: corrupt deflate data ({})", ctx, why));
    }
    if (produced != e.size)
      throw Error(fmt::format("{}: inflated {} bytes, header says {}", ctx, produced, e.size));
  }
  uLong crc = crc32(0L, Z_NULL, 0);
  for (uint64_t off = 0; off < out.size(); off += (1u << 30))
    crc = crc32(crc, out.data() + off,
                static_cast<uInt>(std::min<uint64_t>(out.size() - off, 1u << 30)));
  if (static_cast<uint32_t>(crc) != e.crc32)
    throw Error(fmt::format("{}: CRC-32 mismatch (stored {:08x}, computed {:08x})", ctx, e.crc32,
                            static_cast<uint32_t>(crc)));
  return out;
}

std::vector<std::pair<std::string, NpyArray>> read_npz(const std::string& path) {
  const ZipReader zip = ZipReader::open(path);
  std::vector<std::pair<std::string, NpyArray>> out;
  for (const auto& e : zip.entries()) {
    if (!e.name.empty() && e.name.back() == '/') continue;  // folder entries
    const auto bytes = zip.read(e);
    std::string key = e.name;
    if (key.size() > 4 && key.compare(key.size() - 4, 4, ".npy") == 0) key.resize(key.size() - 4);
    out.emplace_back(key, parse_npy(bytes.data(), bytes.size(),
                                    fmt::format("{}: entry '{}'", zip.what(), e.name)));
  }
  return out;
}

}  // namespace motion

#include "motion/stream/record_stream.h"

#include <fmt/format.h>
#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <istream>
#include <limits>
#include <ostream>
#include <sstream>

#include "motion/core/error.h"

namespace motion {
namespace {

// See docs/record-stream.md for the byte layout.
constexpr uint8_t kStreamMagic[8] = {0x89, 'B', 'I', 'P', 'O', '\r', '\n', 0x1a};
constexpr uint8_t kRecordMagic[4] = {'B', 'R', 'E', 'C'};
constexpr uint8_t kEndMagic[4] = {'B', 'E', 'N', 'D'};
constexpr size_t kStreamHeaderSize = 16;
constexpr size_t kRecordHeaderSize = 24;
constexpr uint32_t kMaxJsonHeader = 16u << 20;  // 16 MiB of JSON is certainly corrupt
// Fuzz builds skip the checksums so that mutated inputs reach the parsers behind them.
#ifdef FUZZING_BUILD_MODE_UNSAFE_FOR_PRODUCTION
constexpr bool kVerifyCrc = false;
#else
constexpr bool kVerifyCrc = true;
#endif

void put_u32(uint8_t* p, uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<uint8_t>(v >> (8 * i));
}
void put_u64(uint8_t* p, uint64_t v) {
  for (int i = 0; i < 8; ++i) p[i] = static_cast<uint8_t>(v >> (8 * i));
}
uint32_t get_u32(const uint8_t* p) {
  uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v |= static_cast<uint32_t>(p[i]) << (8 * i);
  return v;
}
uint64_t get_u64(const uint8_t* p) {
  uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v |= static_cast<uint64_t>(p[i]) << (8 * i);
  return v;
}

uint32_t crc32_of(const void* data, size_t size) {
  uLong crc = crc32(0L, Z_NULL, 0);
  const auto* p = static_cast<const Bytef*>(data);
  while (size > 0) {  // zlib takes uInt lengths
    const uInt n = static_cast<uInt>(std::min<size_t>(size, 1u << 30));
    crc = crc32(crc, p, n);
    p += n;
    size -= n;
  }
  return static_cast<uint32_t>(crc);
}

// Reads up to n bytes; returns how many were read (less only at end of input).
size_t read_some(std::istream& in, void* dst, size_t n) {
  in.read(static_cast<char*>(dst), static_cast<std::streamsize>(n));
  return static_cast<size_t>(in.gcount());
}

// Reads n bytes into `buf` in growing chunks, so that a corrupt length fails on end of input
// rather than on a huge allocation: the buffer never exceeds twice what the input holds.
// Returns the number of bytes read (less than n only at end of input).
template <typename Buffer>
uint64_t read_growing(std::istream& in, uint64_t n, Buffer& buf) {
  buf.clear();
  uint64_t have = 0;
  while (have < n) {
    const uint64_t chunk = std::min<uint64_t>(std::max<uint64_t>(have, 1 << 12), 1 << 26);
    const size_t k = static_cast<size_t>(std::min<uint64_t>(chunk, n - have));
    buf.resize(static_cast<size_t>(have) + k);
    const size_t g = read_some(in, &buf[static_cast<size_t>(have)], k);
    have += g;
    if (g < k) {
      buf.resize(static_cast<size_t>(have));
      break;
    }
  }
  return have;
}

DType parse_dtype_name(const std::string& s, const std::string& what) {
  for (int i = 0; i <= static_cast<int>(DType::kF64); ++i) {
    const auto t = static_cast<DType>(i);
    if (s == dtype_name(t)) return t;
  }
  throw Error(fmt::format("{}: unknown dtype '{}' (expected a NumPy name such as float32)", what, s));
}

std::string record_label(int64_t index, const std::string& name) {
  if (name.empty()) return fmt::format("record {}", index);
  return fmt::format("record {} ('{}')", index, name);
}

}  // namespace

bool is_record_stream(const uint8_t* data, size_t size) {
  return size >= sizeof kStreamMagic && std::memcmp(data, kStreamMagic, sizeof kStreamMagic) == 0;
}

// ---- writer ----

RecordWriter::RecordWriter(std::ostream& out) : out_(out) {}

RecordWriter::~RecordWriter() = default;

void RecordWriter::write_stream_header() {
  uint8_t h[kStreamHeaderSize] = {};
  std::memcpy(h, kStreamMagic, sizeof kStreamMagic);
  put_u32(h + 8, kRecordStreamVersion);
  put_u32(h + 12, 0);  // flags, reserved
  out_.write(reinterpret_cast<const char*>(h), sizeof h);
  header_written_ = true;
}

std::string encode_record_header(const Record& r) {
  const int64_t expect = r.payload.numel() * static_cast<int64_t>(dtype_size(r.payload.dtype));
  if (expect != static_cast<int64_t>(r.payload.bytes.size()))
    throw Error(fmt::format("record '{}': payload of shape {} {} needs {} bytes, has {}", r.name,
                            shape_str(r.payload.shape), dtype_name(r.payload.dtype), expect,
                            r.payload.bytes.size()));
  if (!std::isfinite(r.fps) || r.fps <= 0)
    throw Error(fmt::format("record '{}': fps must be positive, got {}", r.name, r.fps));
  nlohmann::json h = {
      {"kind", record_kind_name(r.kind)},
      {"dtype", dtype_name(r.payload.dtype)},
      {"shape", r.payload.shape},
      {"fps", r.fps},
      {"name", r.name},
      {"captions", r.captions},
      {"meta", r.meta.is_null() ? nlohmann::json::object() : r.meta},
  };
  // Invalid UTF-8 in a caption is replaced rather than failing the whole stream.
  return h.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

void RecordWriter::write(const Record& r) {
  if (finished_) throw Error("RecordWriter: write() after finish()");
  const std::string json = encode_record_header(r);
  if (!header_written_) write_stream_header();
  uint8_t h[kRecordHeaderSize];
  std::memcpy(h, kRecordMagic, 4);
  put_u32(h + 4, static_cast<uint32_t>(json.size()));
  put_u64(h + 8, r.payload.bytes.size());
  put_u32(h + 16, crc32_of(json.data(), json.size()));
  put_u32(h + 20, crc32_of(r.payload.bytes.data(), r.payload.bytes.size()));
  out_.write(reinterpret_cast<const char*>(h), sizeof h);
  out_.write(json.data(), static_cast<std::streamsize>(json.size()));
  out_.write(reinterpret_cast<const char*>(r.payload.bytes.data()),
             static_cast<std::streamsize>(r.payload.bytes.size()));
  if (!out_) throw Error(fmt::format("writing record {} ('{}') failed", n_written_, r.name));
  ++n_written_;
}

void RecordWriter::finish() {
  if (finished_) return;
  if (!header_written_) write_stream_header();
  uint8_t h[kRecordHeaderSize] = {};
  std::memcpy(h, kEndMagic, 4);
  put_u64(h + 8, static_cast<uint64_t>(n_written_));
  put_u32(h + 16, crc32_of(h, 16));
  out_.write(reinterpret_cast<const char*>(h), sizeof h);
  out_.flush();
  if (!out_) throw Error("writing the end of the record stream failed");
  finished_ = true;
}

void RecordWriter::flush() {
  out_.flush();
  if (!out_) throw Error("flushing the record stream failed");
}

// ---- reader ----

RecordReader::RecordReader(std::istream& in, std::string what) : in_(in), what_(std::move(what)) {}

std::string RecordReader::where(const std::string& name) const {
  return fmt::format("{}: {}", what_, record_label(index_, name));
}

void RecordReader::read_stream_header(const uint8_t* magic_already, size_t n_already) {
  uint8_t h[kStreamHeaderSize];
  if (n_already) std::memcpy(h, magic_already, n_already);  // memcpy from nullptr is UB even for 0 bytes
  const size_t got = n_already + read_some(in_, h + n_already, sizeof h - n_already);
  offset_ += got - n_already;
  if (got < sizeof kStreamMagic || std::memcmp(h, kStreamMagic, sizeof kStreamMagic) != 0) {
    if (got == 0) throw Error(fmt::format("{}: empty input, expected a record stream", what_));
    if (got >= 6 && std::memcmp(h, "\x93NUMPY", 6) == 0)
      throw Error(fmt::format("{}: this is a .npy file, not a record stream", what_));
    throw Error(fmt::format("{}: not a record stream (bad magic bytes)", what_));
  }
  if (got < sizeof h)
    throw Error(fmt::format("{}: truncated stream header: expected {} bytes, got {}", what_,
                            sizeof h, got));
  const uint32_t version = get_u32(h + 8);
  if (version < 1 || version > kRecordStreamVersion)
    throw Error(fmt::format("{}: Unsupported record stream version {}.", what_, version));
  const uint32_t flags = get_u32(h + 12);
  if (flags != 0)
    throw Error(fmt::format("{}: unknown stream flags 0x{:x} (expected 0)", what_, flags));
  version_ = static_cast<int>(version);
  header_read_ = true;
}

std::optional<Record> RecordReader::next() {
  if (!header_read_) read_stream_header(nullptr, 0);
  while (true) {
    if (ended_) {
      // After an end marker: end of input, or the next concatenated stream (`cat a b`).
      uint8_t first[1];
      if (read_some(in_, first, 1) == 0) return std::nullopt;
      ++offset_;
      ended_ = false;
      read_stream_header(first, 1);
    }
    uint8_t h[kRecordHeaderSize];
    record_start_ = offset_;
    const size_t got = read_some(in_, h, sizeof h);
    offset_ += got;
    // A cut or damaged record: where in the input it starts.
    const auto at_byte = [this] { return fmt::format(" (the record starts at byte {} of the input)", record_start_); };
    if (got == 0)
      throw Error(fmt::format("{}: stream ends after {} records without its end marker "
                              "(the writer stopped early)", what_, index_));
    if (got >= 4 && std::memcmp(h, kEndMagic, 4) == 0) {
      if (got < sizeof h)
        throw Error(fmt::format("{}: truncated end marker: expected {} bytes, got {}", what_,
                                sizeof h, got));
      if ((kVerifyCrc && get_u32(h + 16) != crc32_of(h, 16)) || get_u32(h + 20) != 0)
        throw Error(fmt::format("{}: end marker checksum mismatch", what_));
      const uint64_t n = get_u64(h + 8);
      if (n != static_cast<uint64_t>(index_ - stream_first_))
        throw Error(fmt::format("{}: end marker counts {} records, read {}", what_, n,
                                index_ - stream_first_));
      ended_ = true;
      stream_first_ = index_;
      continue;
    }
    if (got < 4 || std::memcmp(h, kRecordMagic, 4) != 0)
      throw Error(fmt::format("{}: bad record magic (corrupt or not a record stream)", where("")));
    if (got < sizeof h)
      throw Error(fmt::format("{}: truncated record header: expected {} bytes, got {}{}", where(""),
                              sizeof h, got, at_byte()));
    const uint32_t json_len = get_u32(h + 4);
    const uint64_t payload_len = get_u64(h + 8);
    const uint32_t json_crc = get_u32(h + 16), payload_crc = get_u32(h + 20);
    if (json_len > kMaxJsonHeader)
      throw Error(fmt::format("{}: JSON header of {} bytes is too large (at most {})", where(""),
                              json_len, kMaxJsonHeader));
    std::string json;
    const size_t got_json = static_cast<size_t>(read_growing(in_, json_len, json));
    offset_ += got_json;
    if (got_json < json_len)
      throw Error(fmt::format("{}: truncated JSON header: expected {} bytes, got {}{}", where(""),
                              json_len, got_json, at_byte()));
    if (kVerifyCrc && crc32_of(json.data(), json.size()) != json_crc)
      throw Error(fmt::format("{}: JSON header checksum mismatch: expected {:08x}, got {:08x}{}",
                              where(""), json_crc, crc32_of(json.data(), json.size()), at_byte()));
    Record r;
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(json);
    } catch (const std::exception& e) {
      throw Error(fmt::format("{}: bad JSON header: {}", where(""), e.what()));
    }
    if (!j.is_object()) throw Error(fmt::format("{}: JSON header is not an object", where("")));
    if (j.contains("name") && j["name"].is_string()) r.name = j["name"].get<std::string>();
    const std::string at = where(r.name);
    const auto field = [&](const char* key) -> const nlohmann::json& {
      auto it = j.find(key);
      if (it == j.end()) throw Error(fmt::format("{}: JSON header lacks \"{}\"", at, key));
      return *it;
    };
    const auto& kind = field("kind");
    if (!kind.is_string()) throw Error(fmt::format("{}: \"kind\" is not a string", at));
    try {
      r.kind = parse_record_kind(kind.get<std::string>());
    } catch (const Error& e) {
      throw Error(fmt::format("{}: {}", at, e.what()));
    }
    const auto& dtype = field("dtype");
    if (!dtype.is_string()) throw Error(fmt::format("{}: \"dtype\" is not a string", at));
    r.payload.dtype = parse_dtype_name(dtype.get<std::string>(), at);
    const auto& shape = field("shape");
    if (!shape.is_array() || shape.size() > 32)
      throw Error(fmt::format("{}: \"shape\" must be an array of at most 32 sizes", at));
    uint64_t numel = 1;
    for (const auto& d : shape) {
      if (!d.is_number_unsigned())
        throw Error(fmt::format("{}: \"shape\" entries must be non-negative integers, got {}", at,
                                shape.dump()));
      const uint64_t v = d.get<uint64_t>();
      if (v > static_cast<uint64_t>(std::numeric_limits<int64_t>::max()) ||
          (v != 0 && numel > (std::numeric_limits<uint64_t>::max() / 16) / v))
        throw Error(fmt::format("{}: shape {} is too large", at, shape.dump()));
      numel *= v;
      r.payload.shape.push_back(static_cast<int64_t>(v));
    }
    const uint64_t expect_bytes = numel * dtype_size(r.payload.dtype);
    if (payload_len != expect_bytes)
      throw Error(fmt::format("{}: payload length {} does not match shape {} {}: expected {} bytes",
                              at, payload_len, shape_str(r.payload.shape),
                              dtype_name(r.payload.dtype), expect_bytes));
    if (j.contains("fps")) {
      if (!j["fps"].is_number()) throw Error(fmt::format("{}: \"fps\" is not a number", at));
      r.fps = j["fps"].get<double>();
      if (!std::isfinite(r.fps) || r.fps <= 0)
        throw Error(fmt::format("{}: fps must be positive, got {}", at, r.fps));
    }
    if (j.contains("captions")) {
      const auto& c = j["captions"];
      if (!c.is_array()) throw Error(fmt::format("{}: \"captions\" is not an array", at));
      for (const auto& s : c) {
        if (!s.is_string()) throw Error(fmt::format("{}: captions must be strings", at));
        r.captions.push_back(s.get<std::string>());
      }
    }
    if (j.contains("meta")) {
      if (!j["meta"].is_object()) throw Error(fmt::format("{}: \"meta\" is not an object", at));
      r.meta = std::move(j["meta"]);
    }
    const uint64_t have = read_growing(in_, payload_len, r.payload.bytes);
    offset_ += have;
    if (have < payload_len)
      throw Error(fmt::format("{}: truncated payload: expected {} bytes, got {}{}", at, payload_len, have,
                              at_byte()));
    const uint32_t crc = crc32_of(r.payload.bytes.data(), r.payload.bytes.size());
    if (kVerifyCrc && crc != payload_crc)
      throw Error(fmt::format("{}: payload checksum mismatch: expected {:08x}, got {:08x}{}", at,
                              payload_crc, crc, at_byte()));
    ++index_;
    return r;
  }
}

std::vector<uint8_t> encode_record_stream(const std::vector<Record>& records) {
  std::ostringstream out(std::ios::binary);
  RecordWriter w(out);
  for (const auto& r : records) w.write(r);
  w.finish();
  const std::string s = out.str();
  return std::vector<uint8_t>(s.begin(), s.end());
}

std::vector<Record> decode_record_stream(const uint8_t* data, size_t size, const std::string& what) {
  std::istringstream in(std::string(reinterpret_cast<const char*>(data), size), std::ios::binary);
  RecordReader reader(in, what);
  std::vector<Record> out;
  while (auto r = reader.next()) out.push_back(std::move(*r));
  return out;
}

}  // namespace motion

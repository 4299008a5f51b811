// libFuzzer target for the JSON header of a record (kind, dtype, shape, fps, name, captions and
// the open "meta" object, with its "edits" ranges). The input is the JSON text; the target wraps
// it in a valid one-record stream (correct lengths and CRCs, a zero payload of the size the
// header's shape asks for when that is small), so that every input reaches the JSON code.
// Any input either decodes or throws motion::Error, and what decodes survives a write/read
// round trip and record_edits / add_record_edit.
#include <zlib.h>

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "motion/core/error.h"
#include "motion/core/record.h"
#include "motion/stream/record_stream.h"

namespace {

void put_u32(uint8_t* p, uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<uint8_t>(v >> (8 * i));
}
void put_u64(uint8_t* p, uint64_t v) {
  for (int i = 0; i < 8; ++i) p[i] = static_cast<uint8_t>(v >> (8 * i));
}
uint32_t crc(const uint8_t* p, size_t n) {
  return static_cast<uint32_t>(crc32(0L, p, static_cast<uInt>(n)));
}

// The payload size the header asks for, when it reads as a small valid shape; else 0.
uint64_t payload_size(const uint8_t* data, size_t size) {
  const auto j = nlohmann::json::parse(data, data + size, nullptr, false);
  if (!j.is_object() || !j.contains("shape") || !j["shape"].is_array() || !j.contains("dtype") ||
      !j["dtype"].is_string())
    return 0;
  const std::string dt = j["dtype"].get<std::string>();
  const auto ends = [&](const char* x) { return dt.size() >= 2 && dt.compare(dt.size() - 2, 2, x) == 0; };
  uint64_t n = ends("64") ? 8 : ends("32") ? 4 : ends("16") ? 2 : 1;
  for (const auto& d : j["shape"]) {
    if (!d.is_number_unsigned()) return 0;
    const uint64_t v = d.get<uint64_t>();
    if (v > (1u << 16) || n * v > (1u << 16)) return 0;
    n *= v;
  }
  return n;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size > (1u << 20)) return 0;
  // The stream and end headers as our writer makes them (an empty stream: header + end marker).
  static const std::vector<uint8_t> empty = motion::encode_record_stream({});
  const size_t kStream = 16, kRecord = 24;
  const uint64_t n_payload = payload_size(data, size);
  std::vector<uint8_t> s(empty.begin(), empty.begin() + kStream);
  uint8_t h[kRecord] = {'B', 'R', 'E', 'C'};
  put_u32(h + 4, static_cast<uint32_t>(size));
  put_u64(h + 8, n_payload);
  put_u32(h + 16, crc(data, size));
  const std::vector<uint8_t> payload(n_payload, 0);
  put_u32(h + 20, crc(payload.data(), payload.size()));
  s.insert(s.end(), h, h + kRecord);
  s.insert(s.end(), data, data + size);
  s.insert(s.end(), payload.begin(), payload.end());
  uint8_t end[kRecord] = {};
  std::memcpy(end, empty.data() + kStream, 4);
  put_u64(end + 8, 1);
  put_u32(end + 16, crc(end, 16));
  s.insert(s.end(), end, end + kRecord);

  std::vector<motion::Record> recs;
  try {
    recs = motion::decode_record_stream(s.data(), s.size(), "fuzz");
  } catch (const motion::Error&) {
    return 0;
  }
  for (auto& r : recs) {
    try {
      const auto edits = motion::record_edits(r);
      motion::Record copy = r;
      for (const auto& e : edits) motion::add_record_edit(copy, e);
      (void)motion::record_edits(copy);
    } catch (const motion::Error&) {
    }
  }
  const auto bytes = motion::encode_record_stream(recs);
  const auto back = motion::decode_record_stream(bytes.data(), bytes.size(), "re-encoded");
  if (back.size() != recs.size()) __builtin_trap();
  return 0;
}

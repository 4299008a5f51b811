// libFuzzer target for the record stream reader: any input either decodes or throws
// motion::Error, and decoded records survive a write/read round trip unchanged. The fuzz build
// defines FUZZING_BUILD_MODE_UNSAFE_FOR_PRODUCTION, which skips the CRC checks so that the
// fuzzer can reach the JSON header and payload code.
#include <cstddef>
#include <cstdint>

#include "motion/core/error.h"
#include "motion/stream/record_stream.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::vector<motion::Record> recs;
  try {
    recs = motion::decode_record_stream(data, size, "fuzz");
  } catch (const motion::Error&) {
    return 0;
  }
  for (const auto& r : recs) {
    try {
      (void)r.floats();
    } catch (const motion::Error&) {
    }
    try {
      (void)r.ints();
    } catch (const motion::Error&) {
    }
    try {
      (void)motion::record_edits(r);
    } catch (const motion::Error&) {
    }
  }
  std::vector<uint8_t> bytes;
  try {
    bytes = motion::encode_record_stream(recs);
  } catch (const motion::Error&) {
    __builtin_trap();  // whatever the reader accepts, the writer must write
  }
  const auto back = motion::decode_record_stream(bytes.data(), bytes.size(), "re-encoded");
  if (back.size() != recs.size()) __builtin_trap();
  for (size_t i = 0; i < recs.size(); ++i) {
    const auto &x = recs[i], &y = back[i];
    if (x.kind != y.kind || x.name != y.name || x.fps != y.fps || x.captions != y.captions ||
        x.payload.shape != y.payload.shape || x.payload.bytes != y.payload.bytes)
      __builtin_trap();
  }
  return 0;
}

// libFuzzer target for the .npy parser: any input either parses or throws motion::Error, and
// what parses survives an encode/parse round trip unchanged.
#include <cstddef>
#include <cstdint>

#include "motion/core/error.h"
#include "motion/io/npy.h"
#include "motion/stream/record_stream.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  motion::NpyArray a;
  try {
    a = motion::parse_npy(data, size, "fuzz");
  } catch (const motion::Error&) {
    return 0;
  }
  if (a.dtype != motion::DType::kBool) (void)a.to<float>();
  if (a.dtype != motion::DType::kF16) {
    const auto img = motion::encode_npy(a);
    const auto b = motion::parse_npy(img.data(), img.size(), "re-encoded");
    if (b.dtype != a.dtype || b.shape != a.shape || b.bytes != a.bytes) __builtin_trap();
  }
  try {
    (void)motion::record_from_npy(a, "fuzz", "fuzz");
  } catch (const motion::Error&) {
  }
  return 0;
}

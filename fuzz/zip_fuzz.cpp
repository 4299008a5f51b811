// libFuzzer target for motion::ZipReader: any input must either parse or throw motion::Error.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "motion/core/error.h"
#include "motion/io/zip.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    const motion::ZipReader zip(std::vector<uint8_t>(data, data + size), "'fuzz'");
    for (const auto& e : zip.entries()) {
      // Skip claims of huge entries: reading them is correct but slow for the fuzzer.
      if (e.size > (64u << 20)) continue;
      try {
        zip.read(e);
      } catch (const motion::Error&) {
      }
    }
  } catch (const motion::Error&) {
  }
  return 0;
}

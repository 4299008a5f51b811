// libFuzzer target for safetensors files (our tokenizer, model and evaluator files, and imported
// weights): parse_safetensors_header, the torch-free part of read_safetensors, including the
// __metadata__ strings that the tokenizer and model loaders read. Any input either parses or
// throws bipo::Error, and what parses is consistent: every tensor's byte range lies inside the
// file and matches its shape.
#include <cstddef>
#include <cstdint>

#include "bipo/error.h"
#include "bipo/safetensors_header.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  bipo::SafetensorsHeader h;
  try {
    h = bipo::parse_safetensors_header(data, size, "'fuzz.safetensors'");
  } catch (const bipo::Error&) {
    return 0;
  }
  for (const auto& t : h.tensors) {
    uint64_t n = static_cast<uint64_t>(t.elem_size);
    for (const int64_t d : t.shape) n *= static_cast<uint64_t>(d);
    if (t.begin > t.end || t.end > size || t.end - t.begin != n) __builtin_trap();
  }
  return 0;
}

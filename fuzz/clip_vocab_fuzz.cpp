// libFuzzer target for the CLIP vocabulary (bpe_simple_vocab_16e6.txt.gz): gzip (zlib) and the
// merge-list parser of ClipTokenizer. Any input either loads or throws motion::Error.
//
// A vocabulary must hold all 48894 merges, which small seeds cannot, so most inputs stop at the
// merge count check; the gzip layer and the line parser before it are what this reaches.
#include <cstddef>
#include <cstdint>

#include "fuzz_file.h"
#include "motion/core/error.h"
#include "motion/text/clip_tokenizer.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string& path = fuzz::write_temp(data, size, ".txt.gz");
  try {
    const motion::ClipTokenizer tok(path);
    (void)tok.tokenize("a person walks forward and waves");
  } catch (const motion::Error&) {
  }
  return 0;
}

// libFuzzer target for the CLIP caption pipeline before BPE (captions and prompts are outside
// text): html_unescape, clip_fix_text (ftfy steps), clip_clean_text and clip_pre_tokenize. Any
// input either works or throws motion::Error (invalid UTF-8), and what clip_fix_text accepts
// the later stages accept too.
#include <cstddef>
#include <cstdint>
#include <string>

#include "motion/core/error.h"
#include "motion/text/clip_tokenizer.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  std::string fixed;
  try {
    (void)motion::html_unescape(text);
    fixed = motion::clip_fix_text(text);
  } catch (const motion::Error&) {
    return 0;
  }
  const std::string cleaned = motion::clip_clean_text(fixed);
  (void)motion::clip_pre_tokenize(cleaned);
  return 0;
}

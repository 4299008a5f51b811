// libFuzzer target for the caption files of a HumanML3D-layout dataset (texts/<id>.txt, one
// "caption#tokens#start#end" line per caption): read_captions, which parse_caption_line serves
// for every line (the dataset loader, motion-pack and the record tools read captions this way).
// Any input either reads or throws motion::Error, and every caption that reads survives
// format_caption_line (what motion-pack and the dataset writers store) and a second parse.
#include <cstddef>
#include <cstdint>

#include "fuzz_file.h"
#include "motion/core/error.h"
#include "motion/data/dataset.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string& path = fuzz::write_temp(data, size, ".txt");
  std::vector<motion::Caption> caps;
  try {
    caps = motion::read_captions(path);
  } catch (const motion::Error&) {
    return 0;
  }
  for (const auto& c : caps) {
    const std::string line = motion::format_caption_line(c);
    motion::Caption d;
    try {
      d = motion::parse_caption_line(line, "round trip");
    } catch (const motion::Error&) {
      __builtin_trap();  // a caption we read must be one we can write and read back
    }
    if (d.text != c.text || d.tokens != c.tokens || d.start != c.start || d.end != c.end) __builtin_trap();
  }
  return 0;
}

// libFuzzer target for data.pkl of a torch.save() checkpoint: the input is the pickle, which the
// target stores as "archive/data.pkl" in a zip beside storages "archive/data/0" .. "3" (64 bytes
// each), so that mutations reach the unpickler and torch's allow-list hooks without having to
// keep a zip archive valid. Any input either reads or throws bipo::Error.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "../tests/motion/test_zip.h"
#include "bipo/error.h"
#include "bipo/torch_checkpoint_index.h"
#include "motion/core/error.h"
#include "motion/io/zip.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::vector<std::pair<std::string, std::vector<uint8_t>>> entries;
  entries.emplace_back("archive/data.pkl", std::vector<uint8_t>(data, data + size));
  entries.emplace_back("archive/byteorder", std::vector<uint8_t>{'l', 'i', 't', 't', 'l', 'e'});
  for (int k = 0; k < 4; ++k)
    entries.emplace_back("archive/data/" + std::to_string(k), std::vector<uint8_t>(64, uint8_t(k)));
  const motion::ZipReader zip(test_zip::zip_image(entries), "'fuzz.pth'");
  for (const char* key : {"", "net"}) {
    try {
      for (const auto& [name, t] : bipo::read_torch_checkpoint_index(zip, key)) {
        if (t.numel == 0) continue;  // an empty tensor needs no storage bytes
        const motion::ZipEntry* e = zip.find(t.storage.entry);
        if (!e || e->size < static_cast<uint64_t>(t.storage.numel) * t.storage.elem_size)
          __builtin_trap();  // the index promised the entry and its size
      }
    } catch (const bipo::Error&) {
    }
  }
  return 0;
}

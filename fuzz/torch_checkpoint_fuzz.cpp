// libFuzzer target for the torch.save() checkpoint reader without LibTorch: the input is the
// archive; ZipReader and read_torch_checkpoint_index (the restricted unpickler with torch's
// allow-list, the tensor extent and storage checks) run on it, then every storage entry the index
// names is read. Any input either reads or throws motion::Error / bipo::Error. The torch part of
// read_torch_checkpoint (as_strided + clone of checked ranges) is not linked here.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "bipo/error.h"
#include "bipo/torch_checkpoint_index.h"
#include "motion/core/error.h"
#include "motion/io/zip.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    const motion::ZipReader zip(std::vector<uint8_t>(data, data + size), "'fuzz.pth'");
    for (const char* key : {"", "net"}) {
      try {
        for (const auto& [name, t] : bipo::read_torch_checkpoint_index(zip, key)) {
          if (t.numel == 0) continue;  // an empty tensor needs no storage bytes
          const motion::ZipEntry* e = zip.find(t.storage.entry);
          if (!e) __builtin_trap();  // the index promised the entry
          if (e->size <= (16u << 20)) (void)zip.read(*e);
        }
      } catch (const bipo::Error&) {
      } catch (const motion::Error&) {
      }
    }
  } catch (const motion::Error&) {
  }
  return 0;
}

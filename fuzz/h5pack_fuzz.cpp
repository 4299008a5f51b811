// libFuzzer target for the HDF5 dataset pack reader (read_pack), on top of the HDF5 library:
// the input is written to a file and opened as a pack. Any input either reads or throws
// motion::Error. Only our code is instrumented, so coverage counts read_pack's paths; a crash
// inside libhdf5 itself is a library bug (see fuzz/README.md).
#include <cstddef>
#include <cstdint>

#include "fuzz_file.h"
#include "motion/core/error.h"
#include "motion/data/h5pack.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string& path = fuzz::write_temp(data, size, ".h5");
  try {
    const motion::DatasetPack p = motion::read_pack(path);
    for (int64_t i = 0; i < p.n_clips() && i < 8; ++i) (void)p.clip(i);
    for (const char* s : {"train", "val", "test", "train_val", "all"}) (void)p.split_indices(s);
  } catch (const motion::Error&) {
  }
  return 0;
}

// libFuzzer target for AMASS .npz files: read_npz, then the readers of the AMASS dataset code
// (AmassSequence::load_npz for a motion file, BodyModel::load_npz for an SMPL-H model.npz).
// Any input either reads or throws motion::Error.
#include <cstddef>
#include <cstdint>

#include "fuzz_file.h"
#include "motion/core/error.h"
#include "motion/data/amass.h"
#include "motion/io/zip.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string& path = fuzz::write_temp(data, size, ".npz");
  try {
    (void)motion::read_npz(path);
  } catch (const motion::Error&) {
    return 0;
  }
  try {
    bool has_motion = false;
    (void)motion::AmassSequence::load_npz(path, &has_motion);
  } catch (const motion::Error&) {
  }
  try {
    (void)motion::BodyModel::load_npz(path);
  } catch (const motion::Error&) {
  }
  return 0;
}

// libFuzzer target for BVH text: parse_bvh, then on what parses the forward kinematics, the
// hierarchy rig finder (find_bvh_rig) and the importer (import_bvh with the finder and with the
// "ours" preset). Any input either works or throws motion::Error.
#include <cstddef>
#include <cstdint>
#include <string>

#include "motion/core/error.h"
#include "motion/core/skeleton.h"
#include "motion/interchange/bvh.h"
#include "motion/interchange/bvh_rig.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  motion::Bvh bvh;
  try {
    bvh = motion::parse_bvh(std::string(reinterpret_cast<const char*>(data), size), "'fuzz.bvh'");
  } catch (const motion::Error&) {
    return 0;
  }
  // Bound the work per input: the fuzzer may claim many frames of few channels.
  if (bvh.joints.size() > 256 || bvh.n_frames() * static_cast<int64_t>(bvh.joints.size()) > 20000)
    return 0;
  const auto& skel = motion::Skeleton::t2m();
  try {
    (void)motion::bvh_positions(bvh);
  } catch (const motion::Error&) {
  }
  try {
    const auto rig = motion::find_bvh_rig(bvh, skel);
    (void)motion::bvh_rig_rest_positions(bvh, rig);
    (void)motion::bvh_rig_positions(bvh, rig);
  } catch (const motion::Error&) {
  }
  for (const char* preset : {"auto", "ours"}) {
    motion::BvhImportOptions opt;
    opt.preset = preset;
    try {
      (void)motion::import_bvh(bvh, skel, opt);
    } catch (const motion::Error&) {
    }
  }
  (void)motion::format_bvh(bvh);
  return 0;
}

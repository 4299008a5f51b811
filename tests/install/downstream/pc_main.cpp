// Built with `c++ pc_main.cpp $(pkg-config --cflags --libs libmotion)` against an installed
// libmotion: HumanML3D features of a synthetic clip, written and read back as .npy.
#include <cstdio>
#include <string>

#include "motion/core/features.h"
#include "motion/data/synthetic.h"
#include "motion/io/npy.h"

int main(int argc, char** argv) {
  if (argc != 2) return 2;
  try {
    const auto joints = motion::synth::generate_joints(
        motion::synth::sample_clip(motion::synth::Family::kJump, 2, 1.5));
    const motion::DoubleArray feats = motion::extract_features(joints);
    motion::write_npy(argv[1], feats);
    const motion::DoubleArray back = motion::read_npy_f64(argv[1]);
    std::printf("pkg-config libmotion: features %s %s\n", motion::shape_str(back.shape).c_str(),
                back.data == feats.data ? "round-trip ok" : "differ");
    return back.data == feats.data ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pc_main: error: %s\n", e.what());
    return 1;
  }
}

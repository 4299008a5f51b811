// Uses the installed libmotion and libbipo: a synthetic walk -> HumanML3D features -> joints ->
// SMPL-H parameters, and libbipo's model folder and error type.
#include <cstdio>
#include <filesystem>

#include "motion/core/features.h"
#include "motion/core/skeleton.h"
#include "motion/data/synthetic.h"
#include "motion/interchange/smpl_export.h"
#ifdef DOWNSTREAM_WITH_BIPO
#include "bipo/error.h"
#include "bipo/model_paths.h"
#endif

int main() {
  try {
    const motion::Skeleton& skel = motion::Skeleton::t2m();
    const motion::DoubleArray joints = motion::synth::generate_joints(
        motion::synth::sample_clip(motion::synth::Family::kWalk, 1, 2.0));
    const motion::DoubleArray feats = motion::extract_features(joints);
    const motion::DoubleArray back = motion::recover_joints(feats);
    const motion::SmplMotion smpl =
        motion::solve_smpl(skel, joints, skel.fps, motion::SmplExportOptions{});
    std::printf(
        "motion: %lld frames, %lld features, recovered %lld joints, SMPL-H poses (%lld, %lld)\n",
        static_cast<long long>(joints.dim(0)), static_cast<long long>(feats.dim(1)),
        static_cast<long long>(back.dim(1)), static_cast<long long>(smpl.poses.dim(0)),
        static_cast<long long>(smpl.poses.dim(1)));
#ifdef DOWNSTREAM_WITH_BIPO
    const bool have = std::filesystem::exists(bipo::default_model_path());
    std::printf("bipo: default models %s (%s)\n", have ? "found" : "missing",
                bipo::default_models_dir().c_str());
    if (!std::filesystem::exists(std::filesystem::path(BIPO_MOTION_MODELS_DIR) /
                                 "bipo.safetensors"))
      throw bipo::Error("no bipo.safetensors in the installed models '" BIPO_MOTION_MODELS_DIR "'");
    std::printf("bipo: installed models ok\n");
#endif
  } catch (const std::exception& e) {
    std::fprintf(stderr, "downstream: error: %s\n", e.what());
    return 1;
  }
  return 0;
}

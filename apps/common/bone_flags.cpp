#include "bone_flags.h"

#include "motion/core/skeleton.h"

namespace app {

CLI::Option* add_bone_lengths(CLI::App& cli, std::string& mode) {
  return cli
      .add_option("--bone-lengths", mode,
                  "Bone lengths of the joints (features store positions, so decoded bones stretch "
                  "from frame to frame): clip = every bone set to its median length over the clip, "
                  "directions kept (removes the stretch, keeps the person's proportions); skeleton = "
                  "HumanML3D's canonical skeleton scaled to the clip; off = the joints as they are")
      ->type_name("MODE")
      ->check(CLI::IsMember({"clip", "skeleton", "off"}))
      ->capture_default_str();
}

motion::FloatArray apply_bone_lengths(const std::string& mode, const motion::FloatArray& joints) {
  const motion::BoneLengthMode m = motion::parse_bone_length_mode(mode);
  if (m == motion::BoneLengthMode::kOff) return joints;
  const auto& skel = motion::Skeleton::by_joint_count(static_cast<int>(joints.ndim() == 3 ? joints.dim(1) : 0));
  return motion::project_bone_lengths(skel, joints, m);
}

}  // namespace app

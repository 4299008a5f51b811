// Joint rotations from joint positions, for exporting to rotation-based formats (BVH, glTF).
//
// HumanML3D motions are joint positions. A DCC tool or engine needs a rest pose and per-joint
// local rotations whose forward kinematics reproduce those positions. This solver gets:
//   - swing from each bone direction (exact: FK reproduces every bone direction);
//   - twist from the limb geometry where it is defined: the pelvis and spine3 from their three
//     children (hips + spine, neck + collars), hips/shoulders and knees/elbows from the limb's
//     bending plane, spine1/spine2 from the hip and shoulder lines;
//   - elsewhere (and when a limb is straight, so its plane is undefined) the minimal twist
//     relative to the parent, continued from the previous frame, so no joint flips.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "motion/core/array.h"
#include "motion/core/skeleton.h"

namespace motion {

// A rest pose: per-joint offset from the parent (metres, Y up, facing +Z; root offset 0).
struct RestPose {
  std::vector<Eigen::Vector3d> offsets;  // [J]
  // Rest-frame hinge axes of the limb chains, used to fix the twist of hips/knees and
  // shoulders/elbows (unit, perpendicular to the bone). Zero = no hinge rule.
  std::vector<Eigen::Vector3d> hinge_axis;  // [J]
};

enum class RestPoseKind { kTPose, kFirstFrame };

// kTPose: the skeleton's bone lengths with legs down, spine up, arms out sideways (left arm
// +X), feet and head forward/up. The pelvis and spine3 children keep the clip's own (rigid)
// geometry so that positions round-trip exactly. kFirstFrame: offsets taken from frame 0.
// joints: [T, J, 3].
RestPose make_rest_pose(const Skeleton& skel, const DoubleArray& joints, RestPoseKind kind);

struct PoseTrack {
  DoubleArray root_pos;   // [T, 3]
  DoubleArray local_rot;  // [T, J, 4] (w, x, y, z), rotation of joint j relative to its parent
};

// Solves local rotations whose FK (fk_positions) reproduces `joints` [T, J, 3] up to the bone
// lengths of `rest` (exactly, when the clip's bone lengths and pelvis/spine3 geometry are
// those of `rest`). Throws motion::Error on a wrong shape or non-finite values.
PoseTrack solve_pose(const Skeleton& skel, const RestPose& rest, const DoubleArray& joints);

// Forward kinematics of a PoseTrack over `rest`: [T, J, 3].
DoubleArray fk_positions(const Skeleton& skel, const RestPose& rest, const PoseTrack& track);

// Largest angle (degrees) between consecutive frames' local rotations over all joints.
double max_rotation_jump_deg(const PoseTrack& track, int* at_frame = nullptr, int* at_joint = nullptr);

}  // namespace motion

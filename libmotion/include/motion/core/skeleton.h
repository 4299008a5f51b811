// Skeleton descriptions (HumanML3D's 22-joint SMPL body, KIT-ML's 21 joints) and kinematics.
//
// A skeleton is data: every function that depends on the joint set takes a Skeleton, and no
// function branches on which dataset it is.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <string>
#include <vector>

#include "motion/core/array.h"

namespace motion {

struct Skeleton {
  std::string name;                           // "t2m" (HumanML3D) or "kit"
  int n_joints = 0;
  std::vector<std::string> joint_names;       // [n_joints]
  std::vector<int> parents;                   // [n_joints], -1 for the root
  std::vector<Eigen::Vector3d> raw_offsets;   // [n_joints] unit rest directions parent -> joint
  std::vector<double> bone_lengths;           // [n_joints] target lengths (m), 0 for the root
  std::vector<std::vector<int>> chains;       // kinematic chains in FK/IK order
  std::array<int, 4> face_joints{};           // r_hip, l_hip, r_shoulder, l_shoulder
  std::array<int, 2> foot_left{};             // ankle, foot
  std::array<int, 2> foot_right{};
  int leg_idx1 = 0, leg_idx2 = 0;             // bones whose lengths give the retarget scale
  std::vector<std::pair<int, int>> mirror_pairs;  // (right joint, left joint)
  double fps = 20.0;                          // native frame rate of the dataset
  // Foot contact threshold on the squared per-frame displacement of a foot joint (units^2):
  // 0.002 m^2 for t2m, 0.05 for KIT (HumanML3D's KIT processing, KIT data in millimetres).
  double feet_threshold = 0.002;

  // 4 + 3(J-1) + 6(J-1) + 3J + 4: 263 for t2m, 251 for kit.
  int feature_dim() const { return 4 + 12 * n_joints - 5; }
  // Target offset of joint j: raw_offsets[j] * bone_lengths[j].
  Eigen::Vector3d offset(int j) const { return raw_offsets[j] * bone_lengths[j]; }
  // The joint that mirroring maps j to (j itself on the mid-line).
  int mirror_of(int j) const;
  // mirror_of() for every joint: [n_joints].
  std::vector<int> mirror_permutation() const;
  // A copy whose left/right bone lengths are replaced by their average (names get a
  // "_symmetric" suffix). With it, feature extraction is exactly mirror-equivariant (spec 7.4).
  Skeleton with_symmetric_lengths() const;
  // Checks sizes, parents vs chains, index ranges, unit raw offsets and mirror consistency
  // (mirror of raw_offset[j] == raw_offset[mirror_of(j)]). Throws motion::Error naming the field.
  void validate() const;

  static const Skeleton& t2m();
  static const Skeleton& kit();
  // The skeleton with this feature dim (263 or 251) or joint count (22 or 21); throws otherwise.
  static const Skeleton& by_feature_dim(int dim);
  static const Skeleton& by_joint_count(int n_joints);
};

// Quaternions are w first, Hamilton product, as HumanML3D's common/quaternion.py.
// Eigen::Quaterniond stores (x, y, z, w) internally but its constructor takes (w, x, y, z).

// Forward kinematics: local joint rotations (rotation of the bone that ends at j, as
// HumanML3D's IK defines them; entry 0 is the root rotation) + root positions -> joints.
// local_rot: [T, J, 4] (w, x, y, z) unit quaternions; root: [T, 3].
// Returns [T, J, 3]. For each chain in order, R starts at local_rot[t, 0] and for each joint b
// of the chain R = R * local_rot[t, b], joint[b] = joint[parent] + R * offset(b).
// Quirk kept from HumanML3D: every chain restarts from the root rotation, so the arm chains
// (which start at spine3) do NOT inherit the spine's rotations. To bend the torso and carry
// the arms along, fold the spine rotations into the first arm joints (13, 14 for t2m) yourself.
// The rest pose (all identity) has the arms hanging down and, for t2m, faces +Z with the left
// side at +x; KIT's rest offsets put the right side at +x.
DoubleArray forward_kinematics(const Skeleton& skel, const DoubleArray& local_rot,
                               const DoubleArray& root_pos);

// Inverse kinematics as HumanML3D's `inverse_kinematics_np`: joints [T, J, 3] -> local rotations
// [T, J, 4]. Entry 0 is the root rotation r[t] = qbetween(forward[t], +Z) from the IK facing
// vector (face joints unpacked in the reference's (l_hip, r_hip, sdr_r, sdr_l) order, see spec
// 4.6), Gaussian-smoothed over time when `smooth_forward`, and r[0] forced to the identity.
// forward_kinematics(skel, inverse_kinematics(skel, P), P[:, 0]) rebuilds P with the skeleton's
// bone lengths and P's bone directions. Throws motion::Error on a degenerate pose.
DoubleArray inverse_kinematics(const Skeleton& skel, const DoubleArray& joints,
                               bool smooth_forward = false);

// Forward kinematics from 6D rotations (`forward_kinematics_cont6d`): cont6d [T, J, 6] with
// entry 0 the root rotation; root [T, 3]. Returns [T, J, 3].
DoubleArray forward_kinematics_cont6d(const Skeleton& skel, const DoubleArray& cont6d,
                                      const DoubleArray& root_pos);

}  // namespace motion

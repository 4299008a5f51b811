// AMASS -> HumanML3D raw joints: the SMPL-H body model's joints (no vertices, no skinning) and
// HumanML3D's raw processing (raw_pose_processing.ipynb; spec sections 1, 6 and 7.1 of
// shared/reference/humanml3d-features.md).
//
//   AMASS .npz --amass_to_pose--> pose_data/<...>.npy [T', 52, 3] (20 fps, Y up)
//              --segment_clip---> joints/<new_name>.npy and joints/M<new_name>.npy
//
// The feature pipeline (motion::extract_features) then uses the first 22 joints.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "motion/core/array.h"

namespace motion {

// The joint part of an SMPL / SMPL-H body model: J_regressor applied to the template and to
// the shape blend shapes, and the kinematic tree.
struct BodyModel {
  std::vector<int> parents;  // [J] from kintree_table[0], -1 for the root
  DoubleArray joint_template;   // [J, 3]     J_regressor · v_template
  DoubleArray joint_shapedirs;  // [J, 3, B]  J_regressor · shapedirs[..., :B]

  int n_joints() const { return static_cast<int>(parents.size()); }
  int n_betas() const { return joint_shapedirs.ndim() == 3 ? static_cast<int>(joint_shapedirs.dim(2)) : 0; }

  // Reads a body model .npz (SMPL-H model.npz as AMASS ships it): J_regressor [J, V],
  // v_template [V, 3], shapedirs [V, 3, B'], kintree_table [2, J]. Keeps the first n_betas
  // shape components (HumanML3D: 10). Other entries (strings, posedirs...) are not read.
  static BodyModel load_npz(const std::string& path, int n_betas = 10);

  // Rest joints [J, 3] for shape `betas` (missing betas are 0, extra ones are ignored).
  DoubleArray rest_joints(const std::vector<double>& betas) const;
  // Posed joints [T, J, 3] (the body model's Jtr): forward kinematics of the axis-angle
  // rotations `poses` [T, 3K] (K <= J joints in kintree order; absent joints are unrotated)
  // about the rest joints, plus `trans` [T, 3].
  DoubleArray posed_joints(const DoubleArray& poses, const DoubleArray& trans,
                           const std::vector<double>& betas) const;
};

// One AMASS sequence (.npz): poses [T, 156] (SMPL-H: root 3 + body 63 + hands 90), trans
// [T, 3], betas [16], mocap_framerate and gender ("male", "female" or "neutral").
struct AmassSequence {
  DoubleArray poses;
  DoubleArray trans;
  std::vector<double> betas;
  double fps = 0.0;
  std::string gender;
  // Throws motion::Error naming the file and the key; `has_motion` false for AMASS files
  // without mocap_framerate (shape.npz), which HumanML3D skips.
  static AmassSequence load_npz(const std::string& path, bool* has_motion = nullptr);
};

// HumanML3D's integer thinning stride int(fps / 20); throws when fps < 20.
int downsample_stride(double fps, double target_fps = 20.0);

// HumanML3D's amass_to_pose: every stride-th frame, the body model of the sequence's gender
// (male for "male", female otherwise, as the reference), betas[:10], joints + trans, then
// (x, y, z) -> (x, z, y). Returns [T', J, 3].
DoubleArray amass_to_pose(const AmassSequence& seq, const BodyModel& male, const BodyModel& female);

// One row of HumanML3D's index.csv: source_path,start_frame,end_frame,new_name.
struct IndexRow {
  std::string source_path;  // "./pose_data/KIT/3/kick_high_left02_poses.npy"
  int64_t start_frame = 0;
  int64_t end_frame = 0;    // half open; -1 (HumanAct12) = to the end
  std::string new_name;     // "000000.npy"
};
// Throws motion::Error naming the file and line on a malformed row.
std::vector<IndexRow> read_index_csv(const std::string& path);

bool is_humanact12(const std::string& source_path);
// Frames cut from the start before slicing (Eyes_Japan_Dataset, MPI_HDM05: 60; TotalCapture,
// MPI_Limits: 20; Transitions_mocap: 10; others and HumanAct12: 0).
int64_t leading_trim_frames(const std::string& source_path);

// The HumanML3D clip of `row` from its pose_data array [T, J, 3]: trim, slice
// [start_frame, end_frame) and negate x, except for HumanAct12 rows (used as they are).
// Slicing follows Python: out-of-range bounds are clamped. Throws on an empty result.
DoubleArray segment_clip(const DoubleArray& pose_data, const IndexRow& row);

// The dataset's M copy (spec 7.1): negate x and swap the left/right body joints, and for
// 52-joint data the hand joints too. joints: [T, J, 3] with J = 22, 24 or 52.
DoubleArray mirror_raw_joints(const DoubleArray& joints);

}  // namespace motion

// Joint positions -> SMPL / SMPL-H pose parameters, written as AMASS .npz files (what
// motion-humanml3d and AMASS tools read) or as SMPL pose/trans .npz files.
//
// Frames. Our joints are HumanML3D's: metres, Y up. AMASS files are Z up, and HumanML3D (and
// motion-humanml3d, motion/data/amass.h) reads them with (x, y, z) -> (x, z, y) followed by
// x -> -x. The export applies the inverse, our (x, y, z) -> AMASS (-x, z, y), so that reading
// the file back with amass_to_pose + segment_clip gives our frame again.
//
// Rotations. The first 22 joints of SMPL's kinematic tree are the t2m skeleton. Local rotations
// are solved (motion/interchange/pose_solve.h: swing from bone directions, twist from the limb
// planes) about a rest pose whose joints are
//   - with a body model: J_regressor · (v_template + shapedirs · betas), its first 22 joints;
//   - without one: our skeleton's T-pose (bone lengths of the skeleton, arms out along ±x),
//     in SMPL's rest frame (Y up, facing +Z, left side at +x); skeleton_body_model() gives it.
// Forward kinematics of the result (BodyModel::posed_joints, the FK motion-humanml3d uses)
// reproduces every bone direction whose parent has one child exactly. The pelvis and spine3
// each turn three bones with one rotation, so those bones are a best fit (Kabsch): exact when
// the clip's hips/spine1 and neck/collars keep the rest pose's relative directions (clips made
// by SMPL forward kinematics of the same rest pose). Positions are exact when the bone lengths
// are also the rest pose's. Hands (SMPL-H joints 22..51) are at rest.
#pragma once

#include <string>
#include <vector>

#include "motion/core/array.h"
#include "motion/core/skeleton.h"
#include "motion/data/amass.h"
#include "motion/interchange/pose_solve.h"

namespace motion {

constexpr int kSmplBodyJoints = 22;  // pelvis .. right_wrist, the t2m joints
constexpr int kSmplhPoseDim = 156;   // AMASS poses: 52 joints x 3 (root 3, body 63, hands 90)
constexpr int kSmplPoseDim = 72;     // SMPL pose: 24 joints x 3 (the 22 + two hand joints)
constexpr int kAmassBetas = 16;      // AMASS betas length

// Our axes <-> AMASS axes: (x, y, z) -> (-x, z, y) on every point of `joints` [..., 3]. The map
// is its own inverse. Throws motion::Error when the last dimension is not 3.
DoubleArray swap_amass_axes(const DoubleArray& joints);

// The t2m skeleton's T-pose as a 22-joint body model (parents of the skeleton, rest joints the
// T-pose of make_rest_pose with the pelvis at the origin, no shape blend shapes). Throws when
// `skel` is not the 22-joint t2m skeleton.
BodyModel skeleton_body_model(const Skeleton& skel);

struct SmplExportOptions {
  // Rest joints from this body model (at least 22 joints whose first 22 parents are SMPL's);
  // nullptr: skeleton_body_model(skel). Not owned.
  const BodyModel* body_model = nullptr;
  std::vector<double> betas;       // shape (at most 16); shapes the body model's rest joints
  std::string gender = "neutral";  // "male", "female" or "neutral"
  bool in_place = false;           // remove the root's horizontal (x, z) motion first
  // Throws motion::Error naming the field and the bad value.
  void validate() const;
};

// One clip in SMPL-H parameters, AMASS axes.
struct SmplMotion {
  DoubleArray poses;          // [T, 156] axis-angle (radians); joints 0..21 solved, hands 0
  DoubleArray trans;          // [T, 3] metres: root joint = rest root joint + trans
  std::vector<double> betas;  // [16]
  std::string gender;
  double fps = 20.0;
};

// Solves SMPL-H parameters for our joints [T, 22, 3] (metres, Y up, HumanML3D axes) at `fps`.
// `track` (optional) receives the solved rotations (AMASS axes). Throws motion::Error on a
// wrong skeleton or shape, non-finite values, bad options or a body model that does not fit.
SmplMotion solve_smpl(const Skeleton& skel, const DoubleArray& joints, double fps,
                      const SmplExportOptions& opt, PoseTrack* track = nullptr);

// The rest joints [22, 3] solve_smpl uses for `opt` (body model shaped by betas, or ours).
DoubleArray smpl_rest_joints(const Skeleton& skel, const SmplExportOptions& opt);

// AMASS layout: poses [T, 156] float64, trans [T, 3], betas [16], gender (0-d unicode),
// mocap_framerate (0-d float64). Written atomically; "-" is stdout.
void write_amass_npz(const std::string& path, const SmplMotion& m);
// SMPL layout: pose [T, 72] (the 22 joints + two zero hand joints), trans [T, 3], betas [10],
// gender, mocap_framerate. Written atomically; "-" is stdout.
void write_smpl_params_npz(const std::string& path, const SmplMotion& m);

}  // namespace motion

#include "motion/interchange/smpl_export.h"

#include <fmt/format.h>

#include <Eigen/Geometry>
#include <cmath>

#include "../core/rest_directions.h"
#include "motion/core/error.h"
#include "motion/io/npz_write.h"

namespace motion {
namespace {

using Vec3 = Eigen::Vector3d;

void check_t2m(const Skeleton& skel, const char* what) {
  if (skel.n_joints != kSmplBodyJoints || skel.name != "t2m")
    throw Error(
        fmt::format("{}: expected the 22-joint t2m skeleton (SMPL's body), got '{}' ({} joints)",
                    what, skel.name, skel.n_joints));
}

// Axis-angle of a unit quaternion, angle in [0, pi].
Vec3 axis_angle(Eigen::Quaterniond q) {
  if (q.w() < 0) q.coeffs() *= -1.0;
  const Vec3 v = q.vec();
  const double s = v.norm();
  if (s < 1e-12) return 2.0 * v;  // angle ~ 2 s
  return v / s * (2.0 * std::atan2(s, q.w()));
}

// One frame [1, 22, 3] of rest joints, the input make_rest_pose takes.
DoubleArray as_frame(const DoubleArray& rest22) {
  DoubleArray f({1, kSmplBodyJoints, 3});
  f.data.assign(rest22.data.begin(), rest22.data.begin() + kSmplBodyJoints * 3);
  return f;
}

}  // namespace

DoubleArray swap_amass_axes(const DoubleArray& joints) {
  if (joints.ndim() < 1 || joints.shape.back() != 3)
    throw Error("swap_amass_axes: expected points [..., 3], got " + shape_str(joints.shape));
  DoubleArray out = joints;
  for (int64_t k = 0; k < joints.numel() / 3; ++k) {
    const double* p = joints.ptr() + k * 3;
    out.data[k * 3] = -p[0];
    out.data[k * 3 + 1] = p[2];
    out.data[k * 3 + 2] = p[1];
  }
  return out;
}

BodyModel skeleton_body_model(const Skeleton& skel) {
  check_t2m(skel, "skeleton_body_model");
  using namespace detail;
  // SMPL-like directions for the torso, hips and collars (so that the pelvis and spine3 of
  // HumanML3D clips, which come from SMPL, fit their rest triads), T-pose arms, straight legs
  // and the feet forward as the skeleton's raw offsets.
  const Vec3 left_arm = Vec3::UnitX(), down = -Vec3::UnitY(), fwd = Vec3::UnitZ();
  const Vec3 mx(-1, 1, 1);  // right side: mirror x
  // clang-format off
  const std::vector<Vec3> dir = {  // by t2m joint index
      Vec3::Zero(),  kDirHip,       kDirHip.cwiseProduct(mx),      kDirSpine1,                  //  0..3
      down,          down,          kDirSpine2,                    down,                        //  4..7
      down,          kDirSpine3,    fwd,                           fwd,                         //  8..11
      kDirNeck,      kDirCollar,    kDirCollar.cwiseProduct(mx),   kDirHead,                    // 12..15
      kDirShoulder,  kDirShoulder.cwiseProduct(mx), left_arm,      -left_arm,                   // 16..19
      left_arm,      -left_arm};                                                                // 20..21
  // clang-format on
  BodyModel m;
  m.parents = skel.parents;
  m.joint_template = DoubleArray({kSmplBodyJoints, 3});
  std::vector<Vec3> p(kSmplBodyJoints, Vec3::Zero());
  for (int j = 1; j < kSmplBodyJoints; ++j) {
    p[j] = p[skel.parents[j]] + dir[j].normalized() * skel.bone_lengths[j];
    for (int c = 0; c < 3; ++c) m.joint_template.data[j * 3 + c] = p[j][c];
  }
  m.joint_shapedirs = DoubleArray({kSmplBodyJoints, 3, 0});
  return m;
}

void SmplExportOptions::validate() const {
  if (betas.size() > static_cast<size_t>(kAmassBetas))
    throw Error(
        fmt::format("SMPL export: expected at most {} betas, got {}", kAmassBetas, betas.size()));
  for (size_t i = 0; i < betas.size(); ++i)
    if (!std::isfinite(betas[i]))
      throw Error(fmt::format("SMPL export: beta {} is {}", i, betas[i]));
  if (gender != "male" && gender != "female" && gender != "neutral")
    throw Error(fmt::format("SMPL export: gender '{}' (expected male, female or neutral)", gender));
}

DoubleArray smpl_rest_joints(const Skeleton& skel, const SmplExportOptions& opt) {
  check_t2m(skel, "SMPL export");
  opt.validate();
  if (!opt.body_model) return skeleton_body_model(skel).rest_joints({});
  const BodyModel& bm = *opt.body_model;
  if (bm.n_joints() < kSmplBodyJoints)
    throw Error(fmt::format("SMPL export: body model has {} joints, expected at least {}",
                            bm.n_joints(), kSmplBodyJoints));
  for (int j = 0; j < kSmplBodyJoints; ++j)
    if (bm.parents[j] != skel.parents[j])
      throw Error(
          fmt::format("SMPL export: body model joint {} has parent {}, expected {} (SMPL's tree)",
                      j, bm.parents[j], skel.parents[j]));
  const DoubleArray all = bm.rest_joints(opt.betas);
  DoubleArray rest({kSmplBodyJoints, 3});
  rest.data.assign(all.data.begin(), all.data.begin() + kSmplBodyJoints * 3);
  return rest;
}

SmplMotion solve_smpl(const Skeleton& skel, const DoubleArray& joints, double fps,
                      const SmplExportOptions& opt, PoseTrack* track_out) {
  const DoubleArray rest_joints = smpl_rest_joints(skel, opt);
  if (joints.ndim() != 3 || joints.dim(1) != kSmplBodyJoints || joints.dim(2) != 3 ||
      joints.dim(0) < 1)
    throw Error("SMPL export: expected joints [T, 22, 3] with T >= 1, got " +
                shape_str(joints.shape));
  if (!(fps > 0) || !std::isfinite(fps))
    throw Error(fmt::format("SMPL export: frame rate {} (expected > 0)", fps));
  const int64_t T = joints.dim(0);
  DoubleArray ours = joints;
  if (opt.in_place)
    for (int64_t t = 0; t < T; ++t) {
      const double rx = joints.data[t * 66], rz = joints.data[t * 66 + 2];
      for (int j = 0; j < kSmplBodyJoints; ++j) {
        ours.data[(t * 22 + j) * 3] -= rx;
        ours.data[(t * 22 + j) * 3 + 2] -= rz;
      }
    }
  const DoubleArray target = swap_amass_axes(ours);
  // kFirstFrame on the rest joints: offsets r_j - r_parent, and the hinge axes of that pose.
  const RestPose rest = make_rest_pose(skel, as_frame(rest_joints), RestPoseKind::kFirstFrame);
  PoseTrack track = solve_pose(skel, rest, target);

  SmplMotion m;
  m.poses = DoubleArray({T, kSmplhPoseDim});
  m.trans = DoubleArray({T, 3});
  for (int64_t t = 0; t < T; ++t) {
    for (int j = 0; j < kSmplBodyJoints; ++j) {
      const double* q = track.local_rot.ptr() + (t * kSmplBodyJoints + j) * 4;
      const Vec3 aa = axis_angle(Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized());
      for (int c = 0; c < 3; ++c) m.poses.data[t * kSmplhPoseDim + j * 3 + c] = aa[c];
    }
    // SMPL turns the root about the rest root joint: root = rest root + trans.
    for (int c = 0; c < 3; ++c)
      m.trans.data[t * 3 + c] = track.root_pos.data[t * 3 + c] - rest_joints.data[c];
  }
  m.betas.assign(kAmassBetas, 0.0);
  for (size_t i = 0; i < opt.betas.size(); ++i) m.betas[i] = opt.betas[i];
  m.gender = opt.gender;
  m.fps = fps;
  if (track_out) *track_out = std::move(track);
  return m;
}

namespace {

void check_motion(const SmplMotion& m, const std::string& path) {
  const int64_t T = m.poses.ndim() == 2 ? m.poses.dim(0) : -1;
  if (m.poses.ndim() != 2 || m.poses.dim(1) != kSmplhPoseDim || m.trans.shape != Shape{T, 3} ||
      m.betas.size() != static_cast<size_t>(kAmassBetas))
    throw Error(
        fmt::format("'{}': expected poses [T, 156], trans [T, 3] and 16 betas, got {}, {} and {}",
                    path, shape_str(m.poses.shape), shape_str(m.trans.shape), m.betas.size()));
}

}  // namespace

void write_amass_npz(const std::string& path, const SmplMotion& m) {
  check_motion(m, path);
  NpzWriter w;
  w.add("poses", m.poses);
  w.add("trans", m.trans);
  w.add("betas", DoubleArray({kAmassBetas}, m.betas));
  w.add_string("gender", m.gender);
  w.add("mocap_framerate", DoubleArray(Shape{}, {m.fps}));
  w.write(path);
}

void write_smpl_params_npz(const std::string& path, const SmplMotion& m) {
  check_motion(m, path);
  const int64_t T = m.poses.dim(0);
  DoubleArray pose({T, kSmplPoseDim});
  for (int64_t t = 0; t < T; ++t)
    for (int k = 0; k < kSmplBodyJoints * 3; ++k)
      pose.data[t * kSmplPoseDim + k] = m.poses.data[t * kSmplhPoseDim + k];
  NpzWriter w;
  w.add("pose", pose);
  w.add("trans", m.trans);
  w.add("betas", DoubleArray({10}, std::vector<double>(m.betas.begin(), m.betas.begin() + 10)));
  w.add_string("gender", m.gender);
  w.add("mocap_framerate", DoubleArray(Shape{}, {m.fps}));
  w.write(path);
}

}  // namespace motion

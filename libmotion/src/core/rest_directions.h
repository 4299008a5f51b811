// Private: unit-length-ish rest directions of a natural standing pose, t2m body frame (Y up,
// facing +Z, left side at +x; the right side is the mirror image). They follow the SMPL rest
// pose roughly. Shared by the synthetic motion generator and the SMPL export's own rest pose.
#pragma once

#include <Eigen/Core>

namespace motion {
namespace detail {

inline const Eigen::Vector3d kDirHip(0.58, -0.81, -0.03);      // pelvis -> left hip
inline const Eigen::Vector3d kDirSpine1(0.0, 0.96, -0.28);     // pelvis -> spine1
inline const Eigen::Vector3d kDirSpine2(0.0, 0.98, 0.19);      // spine1 -> spine2
inline const Eigen::Vector3d kDirSpine3(0.0, 1.0, 0.05);       // spine2 -> spine3
inline const Eigen::Vector3d kDirNeck(0.0, 0.99, -0.15);       // spine3 -> neck
inline const Eigen::Vector3d kDirHead(0.0, 0.87, 0.49);        // neck -> head
inline const Eigen::Vector3d kDirCollar(0.53, 0.84, -0.14);    // spine3 -> left collar
inline const Eigen::Vector3d kDirShoulder(0.93, 0.34, -0.14);  // left collar -> left shoulder

}  // namespace detail
}  // namespace motion

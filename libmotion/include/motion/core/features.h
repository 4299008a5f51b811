// HumanML3D's 263-dim motion features: extraction from joint positions (`process_file`) and
// recovery of joint positions (`recover_from_ric`). See shared/reference/humanml3d-features.md.
#pragma once

#include <string>

#include "motion/core/array.h"
#include "motion/core/skeleton.h"

namespace motion {

constexpr int kT2MJoints = 22;
constexpr int kT2MFeatureDim = 263;

struct FeatureOptions {
  const Skeleton* skeleton = &Skeleton::t2m();
  // Retarget to the skeleton's target bone lengths first (4.1). Off only for inputs that
  // already have them (HumanML3D's `extract_features` path).
  bool uniform_skeleton = true;
  // Squared displacement per frame below which a foot joint is in contact (4.5); negative means
  // the skeleton's own (0.002 m^2 for t2m, 0.05 for KIT).
  double feet_threshold = -1.0;
  void validate() const;          // throws motion::Error naming the bad field
};

// joints: [T, J, 3] metres, Y up, at the dataset rate, T >= 2. Returns [T-1, D] (float32 or
// float64 like the input; computed in float64 either way). No heap allocation per frame: the
// work buffers are per thread and reused. Throws motion::Error on a wrong shape, NaN/inf, or a
// degenerate pose (a zero-length bone, a zero or vertical facing vector).
// Deviation from the reference: where HumanML3D's qbetween gives NaN (a bone exactly against its
// rest direction, a heading exactly -Z) this gives the half turn and a finite result.
FloatArray extract_features(const FloatArray& joints, const FeatureOptions& opt = {});
DoubleArray extract_features(const DoubleArray& joints, const FeatureOptions& opt = {});

// features: [N, D] unnormalized. Returns joint positions [N, J, 3] (`recover_from_ric`).
FloatArray recover_joints(const FloatArray& features, const Skeleton& skel = Skeleton::t2m());
DoubleArray recover_joints(const DoubleArray& features, const Skeleton& skel = Skeleton::t2m());

// Joint positions through the rotations (`recover_from_rot`): root from rot_vel/lin_vel/root_y,
// joints 1..J-1 by FK of the rot6d channels with the skeleton's target offsets. [N, J, 3].
FloatArray recover_joints_from_rot(const FloatArray& features,
                                   const Skeleton& skel = Skeleton::t2m());
DoubleArray recover_joints_from_rot(const DoubleArray& features,
                                    const Skeleton& skel = Skeleton::t2m());

// The root's heading rotations r[t] [N, 4] (w, x, y, z) and positions [N, 3]
// (`recover_root_rot_pos`). The skeleton is chosen by the feature dim (263 or 251).
// Either output pointer may be null.
void recover_root(const DoubleArray& features, DoubleArray* root_rot, DoubleArray* root_pos);

// Throws motion::Error("<what>: expected features [N, D] ..., got ...") unless `a` is [N, D]
// with the skeleton's D, N >= 1 and every value finite.
void check_features(const FloatArray& a, const Skeleton& skel, const std::string& what);
void check_joints(const FloatArray& a, const Skeleton& skel, const std::string& what);

struct Record;

// The joint positions [T, J, 3] of a record, in float64: a joints record's own, or its
// unnormalized features recovered (`recover_joints`, in float32 as the renderer and the tools
// do). Returns false and leaves `out` alone for any other record (tokens, normalized features,
// text). Throws motion::Error starting "<what>: " (default: "record '<name>'") on features of a
// width that is no skeleton's, joints that are not [T, J, 3] of a known skeleton, or non-finite
// values.
bool record_joints(const Record& r, DoubleArray& out, const std::string& what = "");

// As record_joints, but any other record is an error too: "<what>: expected joints or
// unnormalized features, got tokens" (or "... got features that are normalized ...").
DoubleArray require_record_joints(const Record& r, const std::string& what = "");

}  // namespace motion

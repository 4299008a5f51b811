// Bone-length projection of joint sequences, and the bone-length spread that measures its need.
//
// HumanML3D's features store joint positions (ric), not rotations, so a decoder's output is not
// tied to a skeleton: its bones stretch and shrink from frame to frame (generated forearms most
// visibly). project_bone_lengths() puts every frame back onto fixed bone lengths. It walks the
// kinematic chains from the root (spec 4.1's closed form): the root stays where it is, and each
// child is placed at parent' + L[child] * unit(P[child] - P[parent]), so every bone keeps its
// direction in every frame and gets its target length.
#pragma once

#include <string>
#include <vector>

#include "motion/core/array.h"
#include "motion/core/skeleton.h"

namespace motion {

// Where the target bone lengths come from.
enum class BoneLengthMode {
  kOff,   // no projection
  // Each bone's median length over the clip's own frames. The default of the tools: it keeps
  // the person's proportions (and a left/right asymmetry the clip has) and removes the
  // per-frame stretch. A clip that already has constant lengths is left as it is.
  kClip,
  // The skeleton's target lengths (HumanML3D: |t2m_raw_offsets| x the canonical lengths of
  // spec section 2) times one scale taken from the clip, s = sum_j median_j / sum_j target_j
  // over the non-root bones: the canonical proportions at the clip's size.
  kSkeleton,
};

// "off", "clip" or "skeleton". Throws motion::Error("bone lengths: unknown mode 'x' (expected
// clip, skeleton or off)").
BoneLengthMode parse_bone_length_mode(const std::string& name);
const char* bone_length_mode_name(BoneLengthMode mode);

// Lengths |P[t, j] - P[t, parent(j)]| of every frame: [T, J], column 0 (the root) is 0.
// joints: [T >= 1, J, 3] of the skeleton, finite. Throws motion::Error naming the expected and
// the actual shape otherwise.
DoubleArray bone_lengths_per_frame(const Skeleton& skel, const DoubleArray& joints);

// Per-bone median over the frames: [J], entry 0 is 0. Even frame counts take the mean of the
// two middle values.
std::vector<double> median_bone_lengths(const Skeleton& skel, const DoubleArray& joints);

// The target lengths [J] for `mode` (kClip or kSkeleton; kOff throws motion::Error).
std::vector<double> target_bone_lengths(const Skeleton& skel, const DoubleArray& joints,
                                        BoneLengthMode mode);

// joints [T, J, 3] -> joints [T, J, 3] whose bone j has length lengths[j] in every frame and the
// input's direction. lengths: [J], entry 0 ignored, the others finite and > 0. A bone of zero
// length in the input (no direction) takes its direction from the previous frame, or from the
// skeleton's rest direction in frame 0. Throws motion::Error on wrong shapes, non-finite joints
// or bad lengths, naming the value.
DoubleArray project_bone_lengths(const Skeleton& skel, const DoubleArray& joints,
                                 const std::vector<double>& lengths);
// target_bone_lengths(mode) then the projection; kOff returns the input unchanged. The float
// overload computes in double.
DoubleArray project_bone_lengths(const Skeleton& skel, const DoubleArray& joints,
                                 BoneLengthMode mode);
FloatArray project_bone_lengths(const Skeleton& skel, const FloatArray& joints,
                                BoneLengthMode mode);

// The spread of each bone's length over the frames: mean and population std per bone [J]
// (root 0), cv = std / mean; mean_cv averages cv over the non-root bones, worst_bone is the
// bone with the largest cv.
struct BoneLengthSpread {
  std::vector<double> mean, std, cv;
  double mean_cv = 0.0;
  int worst_bone = 0;
  double worst_cv = 0.0;
};
BoneLengthSpread bone_length_spread(const Skeleton& skel, const DoubleArray& joints);

}  // namespace motion

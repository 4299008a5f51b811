// Left/right mirroring of joints, features and captions (spec sections 7.1, 7.2 and 7.4).
#pragma once

#include <string>

#include "motion/core/array.h"
#include "motion/core/skeleton.h"

namespace motion {

// Negate x and swap the skeleton's left/right joint slots. joints: [T, J, 3].
FloatArray mirror_joints(const FloatArray& joints, const Skeleton& skel = Skeleton::t2m());
DoubleArray mirror_joints(const DoubleArray& joints, const Skeleton& skel = Skeleton::t2m());
// HumanML3D's raw-joint mirror for the M clips (spec 7.1, `swap_left_right`): negate x and swap
// the right list [2, 5, 8, 11, 14, 17, 19, 21] with the left list [1, 4, 7, 10, 13, 16, 18, 20];
// with 52 SMPL-H joints also the right hand [43,44,45,46,47,48,40,41,42,37,38,39,49,50,51]
// with the left hand [22,23,24,34,35,36,25,26,27,31,32,33,28,29,30], pairwise.
// joints: [T, 22, 3] or [T, 52, 3].
FloatArray mirror_smplh_joints(const FloatArray& joints);
// The exact involution of spec 7.4 on [N, D] features.
// feats: [..., D] with the skeleton's D; any leading dims.
FloatArray mirror_features(const FloatArray& feats, const Skeleton& skel = Skeleton::t2m());
DoubleArray mirror_features(const DoubleArray& feats, const Skeleton& skel = Skeleton::t2m());
// Swaps left/right, clockwise/counterclockwise (anticlockwise, counter-clockwise) and the other
// direction words, keeping case and punctuation: "Turns LEFT, then right." ->
// "Turns RIGHT, then left.". Works on the caption field and on `word/POS` token fields.
// Swapped: left/right, leftward(s)/rightward(s), leftmost/rightmost, lefthand(ed)/righthand(ed),
// leftside/rightside, clockwise/counterclockwise; anticlockwise, anti-clockwise,
// counter-clockwise and "counter clockwise" become clockwise. "right away", "right now" and
// "all right" are kept. Other senses of the words ("he left the room") cannot be told apart
// without a parser and are swapped too.
std::string mirror_caption(const std::string& text);

}  // namespace motion

// Foot-contact cleanup: pins the feet while they are in contact with a two-bone IK on each leg,
// blended in and out, and the foot-skating measure used to judge it.
#pragma once

#include "motion/core/array.h"
#include "motion/core/skeleton.h"

namespace motion {

struct FootCleanupOptions {
  int blend_frames = 4;          // frames over which the correction fades in and out
  double threshold = 0.002;      // contact = squared displacement per frame < threshold (m^2)
  void validate() const;
};

// Contacts [T, 4] in {0, 1}: (left ankle, left foot, right ankle, right foot), from joint
// motion as HumanML3D's feature pipeline defines them (spec 4.5): contact[t, k] = 1 when
// |P[t+1, k] - P[t, k]|^2 < threshold (m^2; 0.002 = 0.89 m/s at 20 fps), with no height test, so
// on a HumanML3D clip's joints they equal its features' contact channels. The last frame repeats
// the one before. max_height > 0 adds a height test that HumanML3D does not have: a foot joint is
// in contact only while it is less than max_height (m) above its own lowest point in the clip.
DoubleArray contacts_from_joints(const Skeleton& skel, const DoubleArray& joints, double threshold = 0.002,
                                 double max_height = 0.0);
// Contacts from features [N, D]: the last four dims, thresholded at 0.5 (so predicted soft
// contacts work too).
DoubleArray contacts_from_features(const FloatArray& features);

// joints [T, J, 3] -> cleaned joints. During each contact run of a foot joint its horizontal
// position is held at the run's mean; the other foot joint moves rigidly with it, the knee is
// re-solved by two-bone IK in the leg's own bending plane, bone lengths are kept.
DoubleArray fix_feet(const Skeleton& skel, const DoubleArray& joints, const DoubleArray& contacts,
                     const FootCleanupOptions& opt = {});

// Mean horizontal speed (cm/s) of the foot joints over the frames where they are in contact.
double foot_skating_cm_s(const Skeleton& skel, const DoubleArray& joints, const DoubleArray& contacts, double fps);

// How far the root leaves its standing height: the measure of a jump.
struct RootRise {
  double standing_m = 0;        // root (pelvis) height standing: the 90th percentile over the feet-down frames
  int64_t standing_frames = 0;  // frames with both feet down (0: the percentile is over every frame)
  double max_rise_m = 0;        // the highest root height above standing
  int64_t frames_above = 0;     // frames at least `rise_m` above standing
  int64_t longest_above = 0;    // the longest run of such frames
  int64_t airborne_frames = 0;  // frames with all four foot joints over 5 cm above their lowest point
};

// joints [T >= 2, J, 3], Y up, metres. A standing frame has a contact on each foot
// (contacts_from_joints with the skeleton's threshold and a 5 cm height test): a frame where the
// person stands, walks or crouches, and not one in flight. Of those frames' root heights the 90th
// percentile is the standing height, so that crouching (a squat, a jump's wind-up) does not
// lower it. `rise_m` > 0.
RootRise root_rise(const Skeleton& skel, const DoubleArray& joints, double rise_m = 0.10);

}  // namespace motion

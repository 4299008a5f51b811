// A deterministic synthetic text-motion dataset: procedural motions on the 22-joint HumanML3D
// skeleton with templated captions, written in the HumanML3D layout (spec section 9).
//
// A clip is a ClipSpec: one or two actions with their continuous parameters, plus the caption
// template choices. Everything random is drawn once, in sample_clip(), from a seeded generator
// that does not depend on the platform; generate_joints() and make_captions() are pure
// functions of the spec. mirror_spec() gives the spec of the mirrored action (left <-> right,
// clockwise <-> counterclockwise), whose captions are mirror_caption() of the original's.
//
// Conventions: metres, Y up, 20 fps; the person starts at the origin facing +Z and +X is the
// person's own left. Heading psi = atan2(forward.x, forward.z): turning left increases it.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "motion/core/array.h"
#include "motion/data/dataset.h"

namespace motion {
namespace synth {

enum class Family : int {
  // locomotion
  kWalk,
  kJog,
  kWalkBackward,
  kSideStepLeft,
  kSideStepRight,
  kTurnLeft,
  kTurnRight,
  kCircleClockwise,
  kCircleCounterclockwise,
  kStepOver,
  // in place
  kJump,
  kSquat,
  kJumpingJacks,
  kBow,
  kClap,
  kStretch,
  // one side of the body
  kWaveLeft,
  kWaveRight,
  kRaiseLeftArm,
  kRaiseRightArm,
  kRaiseBothArms,
  kKickLeft,
  kKickRight,
  kStandLeftLeg,
  kStandRightLeg,
  // two actions in a row ("walks forward then waves with the right hand")
  kCombo,
};
constexpr int kNumFamilies = 26;
constexpr double kFps = 20.0;

// "walk", "wave_left", "circle_counterclockwise", ...
const char* family_name(Family f);
// Throws motion::Error("unknown family 'x' (expected one of: walk, jog, ...)").
Family parse_family(const std::string& name);
std::vector<Family> all_families();
// The family of the mirrored action (wave_left <-> wave_right; walk -> walk).
Family mirror_family(Family f);

// One action. Fields a family does not use keep their defaults; all are in range after
// sample_clip() (validate() throws motion::Error naming the field otherwise).
struct ActionParams {
  Family family = Family::kWalk;  // never kCombo
  double seconds = 4.0;           // duration of this action, s
  double speed = 1.0;             // family speed: m/s for locomotion, a rate factor otherwise
  double amplitude = 0.5;         // 0..1: height of a jump, depth of a squat, angle of a bow...
  int repetitions = 1;            // jumps, squats, claps, kicks, waves, jacks
  double angle = 0.0;             // turns: total heading change (rad, > 0); circles: radius (m)
  double veer = 0.0;              // locomotion: yaw rate (rad/s, > 0 = to the left)
  int lead = 1;                   // +1 left, -1 right: the foot or hand that starts
  int variant = 0;                // a discrete style (raise forward / sideways / overhead...)
  void validate() const;
};

struct ClipSpec {
  Family family = Family::kWalk;      // kCombo when actions.size() == 2
  std::vector<ActionParams> actions;  // 1 or 2
  std::vector<int> caption_choice;    // template and wording picks, drawn by sample_clip()
  uint64_t seed = 0;
  double seconds() const;             // total duration
  int n_frames() const;               // round(seconds * 20) + 1 raw frames
};

// Draws a clip of family `f`. seconds <= 0 picks a family-typical duration in [2, 10] s; a
// positive value is clamped to the family's feasible range and to [2, 10].
ClipSpec sample_clip(Family f, uint64_t seed, double seconds = 0.0);
// Draws the family too (uniform over families) from the seed.
ClipSpec sample_any_clip(uint64_t seed);
ClipSpec mirror_spec(const ClipSpec& spec);

// The raw joints of the clip: [n_frames, 22, 3] float64, made by motion::forward_kinematics of
// per-frame local joint rotations on Skeleton::t2m() (so bone lengths are the target ones).
// Frame 0 has the root at x = z = 0 facing +Z; the floor is y = 0.
DoubleArray generate_joints(const ClipSpec& spec);

// Three different captions, HumanML3D text format (tokens "word/POS", start = end = 0).
std::vector<Caption> make_captions(const ClipSpec& spec);
// The "word/POS" tokens of a caption made from the generator's vocabulary: lower case,
// hyphens removed, punctuation dropped, nouns and verbs lemmatised except 'left'. Throws
// motion::Error naming the word when it is not in the lexicon.
std::vector<std::string> pos_tokens(const std::string& sentence);

// ---- the dataset ----------------------------------------------------------------------

struct SynthOptions {
  std::string out_dir;
  int n_clips = 3000;         // original clips (mirrored copies come on top)
  uint64_t seed = 0;
  bool mirror = false;        // also write HumanML3D-style M<id> mirrored copies
  int threads = 2;
  double train_fraction = 0.80;
  double val_fraction = 0.05;  // the rest is test
  bool write_h5 = true;        // the HDF5 pack <out_dir>/synthetic.h5
  void validate() const;
  static SynthOptions small();  // 48 clips: for tests, seconds to build
};

struct SynthReport {
  int64_t n_clips = 0;   // files written to new_joint_vecs/ (M copies included)
  int64_t n_rows = 0;    // feature rows over all clips
  double seconds = 0.0;  // wall time
};

// Builds the dataset: new_joints/, new_joint_vecs/, texts/, Mean.npy, Std.npy, train.txt,
// val.txt, test.txt, train_val.txt, all.txt, synthetic.json (format tag, version, families) and,
// with write_h5, the pack synthetic.h5 (motion/h5pack.h). Clip i (id %06d) is
// sample_clip(family i mod 26, seed mixed with i); its features are motion::extract_features
// of the raw joints and new_joints/ holds motion::recover_joints of them, as HumanML3D. With
// `mirror`, M<id> is mirror_joints of the raw joints through the same pipeline, with
// mirror_caption'ed texts. Output is byte-identical for the same options whatever the thread
// count. `progress` (optional) is called with (done, total).
SynthReport build_dataset(const SynthOptions& opt,
                          const std::function<void(int64_t, int64_t)>& progress = {});

}  // namespace synth
}  // namespace motion

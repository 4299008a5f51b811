// Families, parameter sampling and mirroring of the synthetic generator (motion/synthetic.h).
#include <algorithm>
#include <cmath>
#include <iterator>

#include "motion/core/error.h"
#include "motion/data/synthetic.h"
#include "synthetic_internal.h"

namespace motion {
namespace synth {
namespace {

constexpr double kPi = 3.14159265358979323846;

struct FamilyInfo {
  Family family;
  const char* name;
  Family mirror;
};

const FamilyInfo kFamilies[kNumFamilies] = {
    {Family::kWalk, "walk", Family::kWalk},
    {Family::kJog, "jog", Family::kJog},
    {Family::kWalkBackward, "walk_backward", Family::kWalkBackward},
    {Family::kSideStepLeft, "side_step_left", Family::kSideStepRight},
    {Family::kSideStepRight, "side_step_right", Family::kSideStepLeft},
    {Family::kTurnLeft, "turn_left", Family::kTurnRight},
    {Family::kTurnRight, "turn_right", Family::kTurnLeft},
    {Family::kCircleClockwise, "circle_clockwise", Family::kCircleCounterclockwise},
    {Family::kCircleCounterclockwise, "circle_counterclockwise", Family::kCircleClockwise},
    {Family::kStepOver, "step_over", Family::kStepOver},
    {Family::kJump, "jump", Family::kJump},
    {Family::kSquat, "squat", Family::kSquat},
    {Family::kJumpingJacks, "jumping_jacks", Family::kJumpingJacks},
    {Family::kBow, "bow", Family::kBow},
    {Family::kClap, "clap", Family::kClap},
    {Family::kStretch, "stretch", Family::kStretch},
    {Family::kWaveLeft, "wave_left", Family::kWaveRight},
    {Family::kWaveRight, "wave_right", Family::kWaveLeft},
    {Family::kRaiseLeftArm, "raise_left_arm", Family::kRaiseRightArm},
    {Family::kRaiseRightArm, "raise_right_arm", Family::kRaiseLeftArm},
    {Family::kRaiseBothArms, "raise_both_arms", Family::kRaiseBothArms},
    {Family::kKickLeft, "kick_left", Family::kKickRight},
    {Family::kKickRight, "kick_right", Family::kKickLeft},
    {Family::kStandLeftLeg, "stand_left_leg", Family::kStandRightLeg},
    {Family::kStandRightLeg, "stand_right_leg", Family::kStandLeftLeg},
    {Family::kCombo, "combo", Family::kCombo},
};

const FamilyInfo& info(Family f) {
  const int i = static_cast<int>(f);
  if (i < 0 || i >= kNumFamilies) throw Error("unknown family id " + std::to_string(i));
  return kFamilies[i];
}

// Draws the parameters of one action. `seconds` > 0 asks for that duration.
ActionParams sample_action(Family f, Rng& r, double seconds) {
  ActionParams a;
  a.family = f;
  a.lead = r.coin() ? 1 : -1;
  a.amplitude = r.uniform();
  a.speed = r.uniform(0.8, 1.3);
  a.repetitions = 1;
  double auto_seconds = r.uniform(3.0, 6.0);
  switch (f) {
    case Family::kWalk:
      a.speed = r.uniform(0.6, 1.3);
      a.veer = r.coin() ? 0.0 : r.uniform(-0.15, 0.15);
      auto_seconds = r.uniform(3.0, 8.0);
      break;
    case Family::kJog:
      a.speed = r.uniform(1.8, 2.8);
      auto_seconds = r.uniform(3.0, 6.0);
      break;
    case Family::kWalkBackward:
      a.speed = r.uniform(0.4, 0.9);
      auto_seconds = r.uniform(3.0, 7.0);
      break;
    case Family::kSideStepLeft:
    case Family::kSideStepRight:
      a.speed = r.uniform(0.2, 0.35);
      auto_seconds = r.uniform(3.0, 6.0);
      break;
    case Family::kTurnLeft:
    case Family::kTurnRight:
      a.variant = r.coin(0.6) ? 0 : 1;
      a.angle = a.variant == 0 ? r.uniform(1.3, 1.9) : r.uniform(2.8, 3.4);
      a.speed = r.uniform(0.8, 1.3);
      auto_seconds = r.uniform(2.5, 4.5);
      break;
    case Family::kCircleClockwise:
    case Family::kCircleCounterclockwise: {
      a.angle = r.uniform(0.8, 1.6);  // radius
      a.speed = r.uniform(0.7, 1.2);
      const double laps = r.uniform(0.75, 1.1);
      auto_seconds = laps * 2 * kPi * a.angle / a.speed + 1.5;
      break;
    }
    case Family::kStepOver:
      a.speed = r.uniform(0.6, 0.9);
      auto_seconds = r.uniform(4.0, 7.0);
      break;
    case Family::kJump:
      a.repetitions = r.range(1, 3);
      a.variant = r.coin(0.6) ? 0 : 1;
      auto_seconds = 0;
      break;
    case Family::kSquat:
      a.repetitions = r.range(1, 4);
      a.variant = r.coin() ? 0 : 1;
      auto_seconds = 0;
      break;
    case Family::kJumpingJacks:
      a.repetitions = r.range(3, 8);
      a.speed = r.uniform(0.8, 1.2);
      auto_seconds = 0;
      break;
    case Family::kBow:
      a.repetitions = r.range(1, 2);
      a.speed = r.uniform(0.7, 1.2);
      auto_seconds = 0;
      break;
    case Family::kClap:
      a.repetitions = r.range(3, 10);
      a.variant = r.coin(0.75) ? 0 : 1;
      auto_seconds = 0;
      break;
    case Family::kStretch:
      a.variant = r.range(0, 2);
      a.repetitions = a.variant == 1 ? r.range(1, 3) : 1;
      auto_seconds = r.uniform(3.0, 6.0);
      break;
    case Family::kWaveLeft:
    case Family::kWaveRight:
      a.repetitions = r.range(2, 6);
      a.variant = r.coin(0.7) ? 0 : 1;
      auto_seconds = 0;
      break;
    case Family::kRaiseLeftArm:
    case Family::kRaiseRightArm:
    case Family::kRaiseBothArms:
      a.repetitions = r.range(1, 3);
      a.variant = r.range(0, 2);
      auto_seconds = 0;
      break;
    case Family::kKickLeft:
    case Family::kKickRight:
      a.repetitions = r.range(1, 3);
      auto_seconds = 0;
      break;
    case Family::kStandLeftLeg:
    case Family::kStandRightLeg:
      a.variant = r.coin() ? 0 : 1;
      auto_seconds = r.uniform(3.0, 7.0);
      break;
    case Family::kCombo:
      throw Error("sample_action: combo is not an action");
  }
  const double idle = r.uniform(0.0, 1.5);
  if (auto_seconds <= 0) auto_seconds = action_min_seconds(a) + idle;
  a.seconds = seconds > 0 ? seconds : auto_seconds;
  // Fewer repetitions when they do not fit.
  while (a.repetitions > 1 && action_min_seconds(a) > std::max(a.seconds, 2.0)) --a.repetitions;
  a.seconds = std::min(10.0, std::max({a.seconds, 2.0, action_min_seconds(a)}));
  return a;
}

const Family kComboFirst[] = {Family::kWalk,         Family::kJog,          Family::kWalkBackward,
                              Family::kSideStepLeft, Family::kSideStepRight, Family::kTurnLeft,
                              Family::kTurnRight,    Family::kJump,         Family::kSquat};
const Family kComboSecond[] = {
    Family::kWaveLeft,      Family::kWaveRight,     Family::kRaiseLeftArm,  Family::kRaiseRightArm,
    Family::kRaiseBothArms, Family::kClap,          Family::kJump,          Family::kSquat,
    Family::kBow,           Family::kKickLeft,      Family::kKickRight,     Family::kStandLeftLeg,
    Family::kStandRightLeg, Family::kJumpingJacks,  Family::kTurnLeft,      Family::kTurnRight,
    Family::kWalk,          Family::kWalkBackward};

}  // namespace

const char* family_name(Family f) { return info(f).name; }

Family parse_family(const std::string& name) {
  std::string list;
  for (const auto& fi : kFamilies) {
    if (name == fi.name) return fi.family;
    list += (list.empty() ? "" : ", ") + std::string(fi.name);
  }
  throw Error("unknown family '" + name + "' (expected one of: " + list + ")");
}

std::vector<Family> all_families() {
  std::vector<Family> out;
  for (const auto& fi : kFamilies) out.push_back(fi.family);
  return out;
}

Family mirror_family(Family f) { return info(f).mirror; }

void ActionParams::validate() const {
  auto bad = [&](const std::string& field, double v, const std::string& want) {
    throw Error(std::string("synthetic action '") + family_name(family) + "': " + field + " = " +
                std::to_string(v) + ", expected " + want);
  };
  if (family == Family::kCombo) throw Error("synthetic action: family 'combo' is not an action");
  if (!(seconds >= 0.5 && seconds <= 10.0)) bad("seconds", seconds, "0.5..10");
  if (!(speed > 0.0 && speed <= 4.0)) bad("speed", speed, "in (0, 4]");
  if (!(amplitude >= 0.0 && amplitude <= 1.0)) bad("amplitude", amplitude, "0..1");
  if (repetitions < 1 || repetitions > 20) bad("repetitions", repetitions, "1..20");
  if (!(std::abs(veer) <= 1.0)) bad("veer", veer, "|veer| <= 1 rad/s");
  if (lead != 1 && lead != -1) bad("lead", lead, "+1 or -1");
  if (variant < 0 || variant > 2) bad("variant", variant, "0..2");
  const bool turn = family == Family::kTurnLeft || family == Family::kTurnRight;
  const bool circle =
      family == Family::kCircleClockwise || family == Family::kCircleCounterclockwise;
  if (turn && !(angle > 0.0 && angle <= 2 * kPi)) bad("angle", angle, "in (0, 2 pi]");
  if (circle && !(angle >= 0.3 && angle <= 5.0)) bad("angle (circle radius)", angle, "0.3..5 m");
}

double ClipSpec::seconds() const {
  double s = 0;
  for (const auto& a : actions) s += a.seconds;
  return s;
}

int ClipSpec::n_frames() const { return static_cast<int>(std::lround(seconds() * kFps)) + 1; }

ClipSpec sample_clip(Family f, uint64_t seed, double seconds) {
  Rng r(seed);
  ClipSpec c;
  c.family = f;
  c.seed = seed;
  if (f == Family::kCombo) {
    const Family first = kComboFirst[r.range(0, static_cast<int>(std::size(kComboFirst)) - 1)];
    Family second = kComboSecond[r.range(0, static_cast<int>(std::size(kComboSecond)) - 1)];
    if (second == first) second = Family::kWaveRight;
    const double total = seconds > 0 ? std::min(10.0, std::max(4.0, seconds)) : r.uniform(5.0, 10.0);
    ActionParams a = sample_action(first, r, r.uniform(0.4, 0.6) * total);
    ActionParams b = sample_action(second, r, std::max(2.0, total - a.seconds));
    if (a.seconds + b.seconds > 10.0) a.seconds = std::max(2.0, 10.0 - b.seconds);
    if (a.seconds + b.seconds > 10.0) b.seconds = 10.0 - a.seconds;
    c.actions = {a, b};
  } else {
    c.actions = {sample_action(f, r, seconds)};
  }
  for (int k = 0; k < 16; ++k) c.caption_choice.push_back(static_cast<int>(r.next() % 1000003));
  return c;
}

ClipSpec sample_any_clip(uint64_t seed) {
  Rng r(seed ^ 0x5EEDF00Dull);
  const Family f = static_cast<Family>(r.range(0, kNumFamilies - 1));
  return sample_clip(f, seed);
}

ClipSpec mirror_spec(const ClipSpec& spec) {
  ClipSpec m = spec;
  m.family = mirror_family(spec.family);
  for (auto& a : m.actions) {
    a.family = mirror_family(a.family);
    a.lead = -a.lead;
    a.veer = -a.veer;
  }
  return m;
}

}  // namespace synth
}  // namespace motion

// Procedural motions of the synthetic dataset (motion/synthetic.h).
//
// A clip is built per frame as a Pose: pelvis position and heading, spine bend, arm directions
// in the chest frame and a pose for each foot (toe position, yaw, pitch, planted or not). Legs
// are solved with a two-bone IK so that a planted foot stays exactly where it landed; the
// pelvis is lowered wherever a planted foot would be out of reach. The joint positions are
// then turned into HumanML3D local rotations and run through motion::forward_kinematics.
//
// Every left/right asymmetry goes through a side sign (+1 left, -1 right) so that the motion
// of a mirrored spec is the mirror image of the original (up to the skeleton's own asymmetric
// bone lengths).
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "motion/core/error.h"
#include "motion/core/skeleton.h"
#include "motion/data/synthetic.h"
#include "../core/rest_directions.h"
#include "synthetic_internal.h"

namespace motion {
namespace synth {
namespace {

using Eigen::Quaterniond;
using Eigen::Vector3d;

constexpr double kPi = 3.14159265358979323846;
constexpr double kDt = 1.0 / kFps;
constexpr double kGravity = 9.81;
constexpr double kToeHeight = 0.03;    // toe joint above the floor when planted, m
constexpr double kAnkleHeight = 0.09;  // ankle joint above the floor when flat, m
constexpr double kToeOut = 0.12;       // rad, feet turned out
constexpr double kStandHeight = 0.985;  // pelvis height standing, m
constexpr double kReach = 0.985;       // planted legs stay within this fraction of full length

// Joint indices per side (0 = left, 1 = right).
constexpr int kHip[2] = {1, 2}, kKnee[2] = {4, 5}, kAnkle[2] = {7, 8}, kFoot[2] = {10, 11};
constexpr int kCollar[2] = {13, 14}, kShoulder[2] = {16, 17}, kElbow[2] = {18, 19};
constexpr int kWrist[2] = {20, 21};

inline double side_sign(int i) { return i == 0 ? 1.0 : -1.0; }
inline int side_index(int sign) { return sign > 0 ? 0 : 1; }
inline double clamp01(double x) { return std::min(1.0, std::max(0.0, x)); }
inline double smooth(double x) {
  x = clamp01(x);
  return x * x * (3 - 2 * x);
}
inline double lerp(double a, double b, double u) { return a + (b - a) * u; }
inline Vector3d lerp(const Vector3d& a, const Vector3d& b, double u) { return a + (b - a) * u; }
// 0 before t0, rises over `ramp` to 1, falls back to 0 over `ramp` before t1.
inline double window(double t, double t0, double t1, double ramp) {
  return smooth((t - t0) / ramp) * smooth((t1 - t) / ramp);
}

Quaterniond rot(const Vector3d& axis, double angle) {
  return Quaterniond(Eigen::AngleAxisd(angle, axis.normalized()));
}
Quaterniond rot_x(double a) { return rot(Vector3d::UnitX(), a); }
Quaterniond rot_y(double a) { return rot(Vector3d::UnitY(), a); }
Quaterniond rot_z(double a) { return rot(Vector3d::UnitZ(), a); }
Vector3d mirror_x(Vector3d v, int side) {
  if (side == 1) v.x() = -v.x();
  return v;
}
Vector3d heading_dir(double yaw) { return Vector3d(std::sin(yaw), 0, std::cos(yaw)); }

// Rest directions of the natural standing pose (kDirHip, kDirSpine1, ...): core/rest_directions.h.
using detail::kDirCollar;
using detail::kDirHead;
using detail::kDirHip;
using detail::kDirNeck;
using detail::kDirShoulder;
using detail::kDirSpine1;
using detail::kDirSpine2;
using detail::kDirSpine3;

const Skeleton& skel() { return Skeleton::t2m(); }
double bone(int j) { return skel().bone_lengths[j]; }
double foot_len(int i) { return bone(kFoot[i]); }
// Foot pitch (rad below horizontal, ankle -> toe) of a flat planted foot.
double flat_pitch(int i) { return std::asin((kAnkleHeight - kToeHeight) / foot_len(i)); }

struct FootPose {
  Vector3d toe = Vector3d::Zero();
  double yaw = 0.0;    // heading of the foot
  double pitch = 0.0;  // rad below horizontal of ankle -> toe; > flat = heel lifted
  bool planted = true;
  Vector3d dir() const {
    return std::cos(pitch) * heading_dir(yaw) - std::sin(pitch) * Vector3d::UnitY();
  }
};

struct Pose {
  Vector3d root = Vector3d::Zero();  // pelvis, world
  double yaw = 0.0;                  // heading of the body
  double pelvis_pitch = 0, pelvis_roll = 0, pelvis_twist = 0;  // roll > 0 leans left
  double spine_pitch = 0, spine_roll = 0, spine_twist = 0, head_pitch = 0;
  Vector3d upper[2], fore[2];  // unit arm directions in the chest frame
  FootPose foot[2];
  double knee_out[2] = {0.0, 0.0};  // knee pole pushed outward (rad)
};

// Arm directions in the chest frame. elev: angle from hanging down (rad); plane: 0 = out to
// the side, pi/2 = forward, -pi/2 = backward; elbow: flexion; twist: humeral rotation (> 0
// turns a flexed forearm upward when the arm is raised to the side).
void arm_dirs(int i, double elev, double plane, double elbow, double twist, Vector3d* upper,
              Vector3d* fore) {
  const double s = side_sign(i);
  const Vector3d down(0, -1, 0);
  const Vector3d n(-std::sin(plane), 0, s * std::cos(plane));
  const Quaterniond qu = rot(n, elev);
  *upper = qu * down;
  *fore = qu * (rot_y(s * twist) * (rot_x(-elbow) * down));
}
// Same, from a forward flexion and a sideways abduction angle.
void arm_flex_abd(int i, double flex, double abd, double elbow, double twist, Vector3d* upper,
                  Vector3d* fore) {
  const double elev = std::hypot(flex, abd);
  const double plane = elev < 1e-9 ? 0.0 : std::atan2(flex, abd);
  arm_dirs(i, elev, plane, elbow, twist, upper, fore);
}
void neutral_arm(int i, Vector3d* upper, Vector3d* fore) {
  arm_flex_abd(i, 0.0, 0.12, 0.25, 0.0, upper, fore);
}
void blend_arm(Pose& p, int i, const Vector3d& upper, const Vector3d& fore, double u) {
  p.upper[i] = lerp(p.upper[i], upper, u).normalized();
  p.fore[i] = lerp(p.fore[i], fore, u).normalized();
}

// Middle joint of a two-bone chain a -> m -> c with lengths l1, l2, bending towards `pole`.
// `c` is pulled in to what the chain can reach.
Vector3d two_bone(const Vector3d& a, Vector3d* c, double l1, double l2, const Vector3d& pole) {
  Vector3d d = *c - a;
  double len = d.norm();
  const double max_len = (l1 + l2) * 0.9995, min_len = std::abs(l1 - l2) + 1e-3;
  if (len < 1e-9) d = Vector3d(0, -1, 0), len = min_len;
  const Vector3d u = d / len;
  len = std::min(max_len, std::max(min_len, len));
  *c = a + u * len;
  const double x = (l1 * l1 - l2 * l2 + len * len) / (2 * len);
  const double h = std::sqrt(std::max(0.0, l1 * l1 - x * x));
  Vector3d p = pole - pole.dot(u) * u;
  if (p.norm() < 1e-9) p = u.unitOrthogonal();
  return a + u * x + p.normalized() * h;
}

Quaterniond qbetween(const Vector3d& a, const Vector3d& b) {
  const Vector3d an = a.normalized(), bn = b.normalized();
  if (an.dot(bn) < -0.999999) return rot(an.unitOrthogonal(), kPi);
  return Quaterniond::FromTwoVectors(an, bn);
}

struct Frames {
  Quaterniond pelvis, chest;
};

Quaterniond spine_part(const Pose& p, double f) {
  return rot_y(f * p.spine_twist) * rot_x(f * p.spine_pitch) * rot_z(-f * p.spine_roll);
}

// Joint positions [22] of a pose; the pelvis rotation goes to *pelvis_rot.
void solve_pose(const Pose& p, Vector3d* pos, Quaterniond* pelvis_rot) {
  const Quaterniond c0 = rot_y(p.yaw + p.pelvis_twist) * rot_x(p.pelvis_pitch) * rot_z(-p.pelvis_roll);
  const Quaterniond c1 = c0 * spine_part(p, 0.3);
  const Quaterniond c2 = c1 * spine_part(p, 0.35);
  const Quaterniond c3 = c2 * spine_part(p, 0.35);
  const Quaterniond cn = c3 * rot_x(0.5 * p.head_pitch);
  const Quaterniond ch = cn * rot_x(0.5 * p.head_pitch);
  *pelvis_rot = c0;
  pos[0] = p.root;
  pos[3] = pos[0] + c1 * kDirSpine1.normalized() * bone(3);
  pos[6] = pos[3] + c2 * kDirSpine2.normalized() * bone(6);
  pos[9] = pos[6] + c3 * kDirSpine3.normalized() * bone(9);
  pos[12] = pos[9] + cn * kDirNeck.normalized() * bone(12);
  pos[15] = pos[12] + ch * kDirHead.normalized() * bone(15);
  for (int i = 0; i < 2; ++i) {
    pos[kHip[i]] = pos[0] + c0 * mirror_x(kDirHip, i).normalized() * bone(kHip[i]);
    pos[kCollar[i]] = pos[9] + c3 * mirror_x(kDirCollar, i).normalized() * bone(kCollar[i]);
    pos[kShoulder[i]] =
        pos[kCollar[i]] + c3 * mirror_x(kDirShoulder, i).normalized() * bone(kShoulder[i]);
    pos[kElbow[i]] = pos[kShoulder[i]] + c3 * p.upper[i].normalized() * bone(kElbow[i]);
    pos[kWrist[i]] = pos[kElbow[i]] + c3 * p.fore[i].normalized() * bone(kWrist[i]);
    // Leg: ankle from the toe, knee from the IK, toe again from the (possibly pulled) ankle.
    const FootPose& f = p.foot[i];
    const Vector3d dir = f.dir();
    Vector3d ankle = f.toe - dir * foot_len(i);
    const double s = side_sign(i);
    const Vector3d pole =
        rot_y(f.yaw + s * p.knee_out[i]) * Vector3d(s * 0.15, 0, 1.0) + c0 * Vector3d(0, 0, 0.5);
    pos[kKnee[i]] = two_bone(pos[kHip[i]], &ankle, bone(kKnee[i]), bone(kAnkle[i]), pole);
    pos[kAnkle[i]] = ankle;
    pos[kFoot[i]] = ankle + dir * foot_len(i);
  }
}

// ---- state shared between consecutive actions ---------------------------------------------

struct State {
  Vector3d root = Vector3d(0, kStandHeight, 0);  // pelvis; y ignored
  double yaw = 0.0;
  FootPose foot[2];
};

// Where foot i stands when the body is at rest at (root, yaw).
FootPose neutral_foot(int i, const Vector3d& root, double yaw) {
  const double s = side_sign(i);
  FootPose f;
  f.yaw = yaw + s * kToeOut;
  f.pitch = flat_pitch(i);
  const Vector3d ankle_body(s * 0.085, 0, -0.03);
  Vector3d ankle = Vector3d(root.x(), 0, root.z()) + rot_y(yaw) * ankle_body;
  ankle.y() = kAnkleHeight;
  f.toe = ankle + f.dir() * foot_len(i);
  f.planted = true;
  return f;
}

State initial_state() {
  State s;
  for (int i = 0; i < 2; ++i) s.foot[i] = neutral_foot(i, s.root, s.yaw);
  return s;
}

Pose standing_pose(const State& st) {
  Pose p;
  p.root = Vector3d(st.root.x(), kStandHeight, st.root.z());
  p.yaw = st.yaw;
  for (int i = 0; i < 2; ++i) {
    p.foot[i] = st.foot[i];
    p.foot[i].planted = true;
    neutral_arm(i, &p.upper[i], &p.fore[i]);
  }
  return p;
}

std::vector<Pose> standing(int n, const State& st) { return std::vector<Pose>(n, standing_pose(st)); }

double frame_time(int k) { return k * kDt; }

// Gaussian smoothing of a series (edge values repeated).
std::vector<double> gauss_smooth(const std::vector<double>& x, double sigma) {
  if (sigma <= 0 || x.empty()) return x;
  const int r = static_cast<int>(std::ceil(3 * sigma));
  std::vector<double> w(2 * r + 1);
  double sum = 0;
  for (int k = -r; k <= r; ++k) sum += (w[k + r] = std::exp(-0.5 * k * k / (sigma * sigma)));
  std::vector<double> y(x.size());
  const int n = static_cast<int>(x.size());
  for (int t = 0; t < n; ++t) {
    double acc = 0;
    for (int k = -r; k <= r; ++k) acc += w[k + r] * x[std::min(n - 1, std::max(0, t + k))];
    y[t] = acc / sum;
  }
  return y;
}

// Lowers the pelvis wherever a planted foot would be out of reach, smoothly.
void enforce_reach(std::vector<Pose>& poses) {
  const int n = static_cast<int>(poses.size());
  std::vector<double> deficit(n, 0.0);
  for (int t = 0; t < n; ++t) {
    const Pose& p = poses[t];
    const Quaterniond c0 =
        rot_y(p.yaw + p.pelvis_twist) * rot_x(p.pelvis_pitch) * rot_z(-p.pelvis_roll);
    for (int i = 0; i < 2; ++i) {
      if (!p.foot[i].planted) continue;
      const Vector3d hip = p.root + c0 * mirror_x(kDirHip, i).normalized() * bone(kHip[i]);
      const Vector3d ankle = p.foot[i].toe - p.foot[i].dir() * foot_len(i);
      const double reach = kReach * (bone(kKnee[i]) + bone(kAnkle[i]));
      const double dxz = std::hypot(hip.x() - ankle.x(), hip.z() - ankle.z());
      const double max_dy = std::sqrt(std::max(0.0, reach * reach - dxz * dxz));
      deficit[t] = std::max(deficit[t], (hip.y() - ankle.y()) - max_dy);
    }
  }
  // Dilate then smooth, so the smoothed deficit still covers the original one.
  std::vector<double> dil(n, 0.0);
  for (int t = 0; t < n; ++t)
    for (int k = -3; k <= 3; ++k) dil[t] = std::max(dil[t], deficit[std::min(n - 1, std::max(0, t + k))]);
  std::vector<double> sm = gauss_smooth(dil, 1.5);
  for (int t = 0; t < n; ++t) poses[t].root.y() -= std::max(sm[t], deficit[t]) + (deficit[t] > 0 ? 1e-4 : 0);
}

// ---- locomotion -----------------------------------------------------------------------------

struct Gait {
  double step_freq = 1.8;     // steps per second (both feet)
  double duty = 0.6;          // fraction of a cycle each foot is planted
  double swing_height = 0.08;
  double height = 0.95;       // pelvis height while moving
  double bob = 0.02;
  double heel = 0.45;         // heel lift before toe-off (rad) for a 0.6 m step
  double arm_swing = 0.45;    // arm swing (rad) per 0.6 m of foot separation
  double elbow = 0.3;
  double lean = 0.05;
  bool running = false;
  int lead = 1;               // first foot to lift (+1 left)
  // Landing target time offsets after touchdown (s), per foot role; < 0: half the stance.
  double delta_lead = -1, delta_trail = -1;
  int high_swing = -1;        // index (in time order) of the first of two high swings, -1 none
  double high_height = 0.35;
};

struct Swing {
  double t0, t1;
  FootPose from, to;
  double height;
  double lift;  // heel lift at toe-off (rad)
};

// Root path: positions (y ignored) and yaw per frame, with the time span of the movement.
struct Path {
  std::vector<Vector3d> pos;
  std::vector<double> yaw;
  double t_begin = 0, t_end = 0;
  Vector3d at(double t) const {
    const double f = std::min<double>(pos.size() - 1, std::max(0.0, t * kFps));
    const int k = std::min<int>(static_cast<int>(f), static_cast<int>(pos.size()) - 2);
    return lerp(pos[k], pos[k + 1], f - k);
  }
  double yaw_at(double t) const {
    const double f = std::min<double>(yaw.size() - 1, std::max(0.0, t * kFps));
    const int k = std::min<int>(static_cast<int>(f), static_cast<int>(yaw.size()) - 2);
    return lerp(yaw[k], yaw[k + 1], f - k);
  }
};

// A path that moves with body-frame velocity `vel_body` (m/s) and yaw rate `yaw_rate`, both
// scaled by a smooth envelope that is on between t0 and t1.
Path integrate_path(const State& st, int n, const Vector3d& vel_body, double yaw_rate, double t0,
                    double t1, double ramp) {
  Path p;
  p.pos.resize(n);
  p.yaw.resize(n);
  Vector3d x(st.root.x(), 0, st.root.z());
  double yaw = st.yaw;
  for (int k = 0; k < n; ++k) {
    p.pos[k] = x;
    p.yaw[k] = yaw;
    const double tm = frame_time(k) + 0.5 * kDt;
    const double e = window(tm, t0, t1, ramp);
    const double yaw_mid = yaw + 0.5 * e * yaw_rate * kDt;
    x += rot_y(yaw_mid) * vel_body * (e * kDt);
    yaw += e * yaw_rate * kDt;
  }
  p.t_begin = t0;
  p.t_end = t1;
  return p;
}

std::vector<Pose> locomote(const Path& path, const Gait& g, const State& st) {
  const int n = static_cast<int>(path.pos.size());
  const double t_last = frame_time(n - 1);
  const double cycle = 2.0 / g.step_freq;
  const double swing_time = (1.0 - g.duty) * cycle;
  const double stance_time = g.duty * cycle;
  std::vector<Swing> swings[2];
  for (int i = 0; i < 2; ++i) {
    const bool lead = side_index(g.lead) == i;
    double delta = lead ? g.delta_lead : g.delta_trail;
    if (delta < 0) delta = 0.5 * stance_time;
    FootPose cur = st.foot[i];
    cur.pitch = flat_pitch(i);
    for (double ts = path.t_begin + (lead ? 0.05 : 0.05 + 0.5 * cycle);
         ts <= path.t_end + 0.6 * cycle && ts + swing_time <= t_last - 0.05; ts += cycle) {
      const double te = ts + swing_time;
      const double m = std::min(t_last, te + delta);
      FootPose to = neutral_foot(i, path.at(m), path.yaw_at(m));
      const double dist = (to.toe - cur.toe).norm();
      if (dist < 0.025 && std::abs(to.yaw - cur.yaw) < 0.07) continue;
      const double fwd = (to.toe - cur.toe).dot(heading_dir(cur.yaw));
      const double lift = g.heel * clamp01(fwd / 0.6);
      swings[i].push_back({ts, te, cur, to, g.swing_height, lift});
      cur = to;
    }
  }
  if (g.high_swing >= 0) {
    // The k-th and (k+1)-th swings in time order go high (stepping over something).
    std::vector<std::pair<double, Swing*>> order;
    for (int i = 0; i < 2; ++i)
      for (auto& s : swings[i]) order.push_back({s.t0, &s});
    std::sort(order.begin(), order.end(),
              [](const auto& a, const auto& b) { return a.first < b.first; });
    for (int k = g.high_swing; k < g.high_swing + 2 && k < static_cast<int>(order.size()); ++k)
      order[k].second->height = g.high_height;
  }

  std::vector<Pose> poses(n);
  std::vector<double> y_off(n, 0.0), sway(n, 0.0), activity(n, 0.0);
  for (int k = 0; k < n; ++k) {
    const double t = frame_time(k);
    Pose& p = poses[k];
    p.root = path.pos[k];
    p.yaw = path.yaw[k];
    int n_planted = 0;
    bool near_swing = false;
    for (int i = 0; i < 2; ++i) {
      const auto& sw = swings[i];
      FootPose f = st.foot[i];
      f.pitch = flat_pitch(i);
      f.planted = true;
      const Swing* next = nullptr;
      for (const auto& s : sw) {
        if (std::abs(t - s.t0) < 0.5 || std::abs(t - s.t1) < 0.5) near_swing = true;
        if (t >= s.t1) {
          f = s.to;
          f.pitch = flat_pitch(i);
          f.planted = true;
        } else if (t >= s.t0) {
          const double u = (t - s.t0) / (s.t1 - s.t0);
          const double e = smooth(u);
          f.toe = lerp(s.from.toe, s.to.toe, e);
          f.toe.y() = kToeHeight + s.height * std::sin(kPi * u);
          f.yaw = lerp(s.from.yaw, s.to.yaw, e);
          f.pitch = lerp(flat_pitch(i) + s.lift, flat_pitch(i), smooth(u * 1.4)) -
                    0.25 * std::sin(kPi * u) * (s.height > 0.15 ? 1.0 : 0.3);
          f.planted = false;
          next = nullptr;
          break;
        } else {
          next = &s;
          break;
        }
      }
      if (f.planted && next) {
        const double lift_time = 0.35 * stance_time;
        f.pitch += next->lift * smooth((t - (next->t0 - lift_time)) / lift_time);
      }
      p.foot[i] = f;
      n_planted += f.planted ? 1 : 0;
    }
    activity[k] = near_swing ? 1.0 : 0.0;
    if (g.running)
      y_off[k] = n_planted == 0 ? g.bob : (n_planted == 1 ? -0.6 * g.bob : -g.bob);
    else
      y_off[k] = n_planted == 2 ? -g.bob : 0.0;
    // Shift the pelvis over the supporting foot.
    Vector3d support = Vector3d::Zero();
    int n_sup = 0;
    for (int i = 0; i < 2; ++i)
      if (p.foot[i].planted) support += p.foot[i].toe, ++n_sup;
    const Vector3d mid = 0.5 * (p.foot[0].toe + p.foot[1].toe);
    if (n_sup > 0) support /= n_sup; else support = mid;
    const Vector3d lateral = rot_y(p.yaw) * Vector3d::UnitX();
    sway[k] = 0.3 * (support - mid).dot(lateral);
  }
  activity = gauss_smooth(activity, 4.0);
  y_off = gauss_smooth(y_off, 1.5);
  sway = gauss_smooth(sway, 2.0);
  for (int k = 0; k < n; ++k) {
    Pose& p = poses[k];
    const double a = activity[k];
    const double t = frame_time(k);
    p.root.y() = lerp(kStandHeight, g.height, a) + a * y_off[k];
    p.root += rot_y(p.yaw) * Vector3d::UnitX() * (sway[k] * a);
    const Vector3d fwd = heading_dir(p.yaw);
    const double sep = (p.foot[0].toe - p.foot[1].toe).dot(fwd);  // > 0: left foot ahead
    p.pelvis_twist = -0.15 * sep;
    p.spine_twist = 0.3 * sep + 0.5 * (path.yaw_at(t + 0.3) - path.yaw_at(t));
    p.spine_pitch = a * g.lean;
    p.head_pitch = a * 0.08;
    for (int i = 0; i < 2; ++i) {
      // The arm swings with the opposite leg.
      const double swing = std::max(-0.7, std::min(0.7, -side_sign(i) * g.arm_swing * sep / 0.6));
      arm_flex_abd(i, swing, 0.12, lerp(0.25, g.elbow, a) + 0.15 * std::max(0.0, swing), 0.0,
                   &p.upper[i], &p.fore[i]);
    }
  }
  return poses;
}

// ---- action generators ----------------------------------------------------------------------

int frames_of(double seconds) { return std::max(2, static_cast<int>(std::lround(seconds * kFps))); }

Gait walk_gait(const ActionParams& a) {
  Gait g;
  const double v = std::abs(a.speed);
  g.step_freq = 1.5 + 0.5 * clamp01((v - 0.6) / 0.7);
  g.duty = 0.6;
  g.height = 0.975 - 0.025 * clamp01((v - 0.6) / 0.7);
  g.lead = a.lead;
  return g;
}

std::vector<Pose> gen_locomotion(const ActionParams& a, int n, const State& st) {
  const double T = frame_time(n - 1);
  Gait g = walk_gait(a);
  Vector3d vel(0, 0, a.speed);
  double yaw_rate = a.veer;
  const double t0 = 0.15;
  double t1 = T - (2.0 / g.step_freq) - 0.25;
  double ramp = 0.6;
  switch (a.family) {
    case Family::kWalk:
      break;
    case Family::kStepOver:
      g.high_swing = 2;
      g.high_height = 0.28 + 0.2 * a.amplitude;
      break;
    case Family::kJog:
      g.step_freq = 2.5 + 0.5 * clamp01((a.speed - 1.8) / 1.0);
      g.duty = 0.36;
      g.swing_height = 0.14;
      g.height = 0.9;
      g.bob = 0.025;
      g.heel = 0.6;
      g.arm_swing = 0.6;
      g.elbow = 1.5;
      g.lean = 0.15;
      g.running = true;
      t1 = T - (2.0 / g.step_freq) - 0.35;
      break;
    case Family::kWalkBackward:
      vel = Vector3d(0, 0, -a.speed);
      g.step_freq = 1.4 + 0.4 * clamp01((a.speed - 0.4) / 0.5);
      g.heel = 0.0;
      g.lean = -0.03;
      g.height = 0.95;
      break;
    case Family::kSideStepLeft:
    case Family::kSideStepRight: {
      const double s = a.family == Family::kSideStepLeft ? 1.0 : -1.0;
      vel = Vector3d(s * a.speed, 0, 0);
      g.step_freq = 1.6;
      g.heel = 0.0;
      g.arm_swing = 0.0;
      g.swing_height = 0.06;
      g.height = 0.96;
      g.lead = static_cast<int>(s);
      g.delta_lead = 0.5 * 2.0 / g.step_freq + 0.1;
      g.delta_trail = 0.0;
      break;
    }
    case Family::kTurnLeft:
    case Family::kTurnRight: {
      const double s = a.family == Family::kTurnLeft ? 1.0 : -1.0;
      vel = Vector3d::Zero();
      g.step_freq = 1.6 + 0.5 * clamp01(a.speed - 0.8);
      g.heel = 0.0;
      g.arm_swing = 0.0;
      g.swing_height = 0.06;
      g.height = 0.965;
      g.lead = static_cast<int>(s);
      // Constant yaw rate inside the window gives the total angle.
      const double span = std::max(0.6, t1 - t0 - ramp);
      yaw_rate = s * a.angle / span;
      ramp = std::min(ramp, 0.5 * (t1 - t0));
      break;
    }
    case Family::kCircleClockwise:
    case Family::kCircleCounterclockwise: {
      const double s = a.family == Family::kCircleCounterclockwise ? 1.0 : -1.0;
      yaw_rate = s * a.speed / a.angle;
      break;
    }
    default:
      throw Error(std::string("gen_locomotion: not a locomotion family: ") + family_name(a.family));
  }
  t1 = std::max(t1, t0 + 2 * ramp);
  Path path = integrate_path(st, n, vel, yaw_rate, t0, t1, ramp);
  return locomote(path, g, st);
}

// Places an activity of `active` seconds in the middle of the clip.
double centred_start(int n, double active) {
  return std::max(0.1, 0.5 * (frame_time(n - 1) - active));
}

double jump_seconds(const ActionParams& a) {
  const double h = 0.1 + 0.3 * a.amplitude;
  const double tf = std::sqrt(8 * h / kGravity);
  return (0.3 + 0.3 / a.speed) + 0.15 + tf + 0.2 + 0.3 / a.speed + 0.15;
}

std::vector<Pose> gen_jump(const ActionParams& a, int n, const State& st) {
  std::vector<Pose> poses = standing(n, st);
  const double h = 0.1 + 0.3 * a.amplitude;
  const double tf = std::sqrt(8 * h / kGravity);
  const double v0 = 0.5 * kGravity * tf;
  const double dist = a.variant == 1 ? 0.3 + 0.4 * a.amplitude : 0.0;
  const double crouch = 0.3 + 0.3 / a.speed, push = 0.15, land = 0.2, recover = 0.3 / a.speed;
  const double one = jump_seconds(a);
  const double t_start = centred_start(n, one * a.repetitions);
  const double dc = 0.14 + 0.1 * a.amplitude, dl = 0.12 + 0.08 * a.amplitude;
  const double y_to = kStandHeight + 0.045;
  const Vector3d fwd = heading_dir(st.yaw);
  FootPose feet[2] = {st.foot[0], st.foot[1]};
  for (int r = 0; r < a.repetitions; ++r) {
    const double tj = t_start + r * one;
    const double t_push = tj + crouch, t_fly = t_push + push, t_land = t_fly + tf;
    const double t_rec = t_land + land;
    FootPose land_feet[2];
    for (int i = 0; i < 2; ++i) {
      land_feet[i] = feet[i];
      land_feet[i].toe += fwd * dist;
    }
    for (int k = 0; k < n; ++k) {
      const double t = frame_time(k);
      if (t < tj || (r + 1 < a.repetitions && t >= tj + one)) continue;
      Pose& p = poses[k];
      double y = kStandHeight, prog = 0, lift = 0, arm_flex = 0, lean = 0;
      if (t < t_push) {
        const double u = smooth((t - tj) / crouch);
        y = kStandHeight - dc * u;
        arm_flex = -0.7 * u;
        lean = 0.45 * u;
      } else if (t < t_fly) {
        const double u = smooth((t - t_push) / push);
        y = lerp(kStandHeight - dc, y_to, u);
        lift = 0.6 * u;
        arm_flex = lerp(-0.7, 2.4, u);
        lean = lerp(0.45, 0.1, u);
        prog = 0.1 * u;
      } else if (t < t_land) {
        const double tau = t - t_fly;
        y = y_to + v0 * tau - 0.5 * kGravity * tau * tau;
        lift = 0.6;
        arm_flex = 2.4 - 0.6 * tau / tf;
        lean = 0.1;
        prog = 0.1 + 0.9 * tau / tf;
      } else if (t < t_rec) {
        const double u = (t - t_land) / land;
        y = y_to - (y_to - (kStandHeight - dl)) * std::sin(0.5 * kPi * u);
        lift = 0.6 * (1 - smooth(u * 2.5));
        arm_flex = lerp(1.8, 0.3, smooth(u));
        lean = 0.35 * smooth(u);
        prog = 1;
      } else {
        const double u = smooth((t - t_rec) / recover);
        y = lerp(kStandHeight - dl, kStandHeight, u);
        arm_flex = lerp(0.3, 0.0, u);
        lean = lerp(0.35, 0.0, u);
        prog = 1;
      }
      p.root = Vector3d(st.root.x(), y, st.root.z()) + fwd * (dist * r + dist * prog);
      p.spine_pitch = lean;
      p.pelvis_pitch = 0.3 * lean;
      p.head_pitch = -0.2 * lean;
      for (int i = 0; i < 2; ++i) {
        FootPose f = t < t_fly ? feet[i] : land_feet[i];
        if (t >= t_fly && t < t_land) {
          f.toe = lerp(feet[i].toe, land_feet[i].toe, prog);
          f.toe.y() = kToeHeight + std::max(0.0, y - y_to);
          f.planted = false;
        }
        f.pitch = flat_pitch(i) + lift;
        p.foot[i] = f;
        arm_flex_abd(i, arm_flex, 0.15, 0.3 + 0.2 * std::abs(arm_flex), 0.0, &p.upper[i], &p.fore[i]);
      }
    }
    for (int i = 0; i < 2; ++i) feet[i] = land_feet[i];
  }
  return poses;
}

std::vector<Pose> gen_squat(const ActionParams& a, int n, const State& st) {
  std::vector<Pose> poses = standing(n, st);
  const double depth = 0.18 + 0.27 * a.amplitude;
  const double period = 2.0 / a.speed;
  const double t0 = centred_start(n, period * a.repetitions);
  const Vector3d fwd = heading_dir(st.yaw);
  for (int k = 0; k < n; ++k) {
    const double t = frame_time(k);
    const double u = (t - t0) / period;
    if (u < 0 || u > a.repetitions) continue;
    const double w = 0.5 - 0.5 * std::cos(2 * kPi * u);  // 0 up, 1 down
    const double arms = window(u, 0, a.repetitions, 0.35);
    Pose& p = poses[k];
    p.root.y() = kStandHeight - depth * w;
    p.root -= fwd * (0.3 * depth * w);
    p.spine_pitch = (0.2 + 0.9 * depth) * w;
    p.pelvis_pitch = 0.5 * depth * w;
    p.head_pitch = -0.4 * depth * w;
    for (int i = 0; i < 2; ++i) {
      p.knee_out[i] = 0.25 * w;
      Vector3d up, fo;
      if (a.variant == 0) {
        arm_flex_abd(i, 1.45, 0.1, 0.1, 0.0, &up, &fo);
        blend_arm(p, i, up, fo, arms);
      } else {
        arm_flex_abd(i, -(p.spine_pitch + p.pelvis_pitch) * 0.8, 0.15, 0.3, 0.0, &up, &fo);
        blend_arm(p, i, up, fo, 1.0);
      }
    }
  }
  return poses;
}

std::vector<Pose> gen_jumping_jacks(const ActionParams& a, int n, const State& st) {
  std::vector<Pose> poses = standing(n, st);
  const double period = 0.95 / a.speed;
  const double t0 = centred_start(n, period * a.repetitions);
  const double width = 0.16 + 0.12 * a.amplitude;
  const Vector3d lateral = rot_y(st.yaw) * Vector3d::UnitX();
  for (int k = 0; k < n; ++k) {
    const double t = frame_time(k);
    const double u = (t - t0) / period;
    if (u < 0 || u > a.repetitions) continue;
    const double ph = u - std::floor(u);
    // Hop out in [0, 0.3), stay open until 0.5, hop in [0.5, 0.8), stay closed.
    double open, hop = 0;
    if (ph < 0.3) open = smooth(ph / 0.3), hop = std::sin(kPi * ph / 0.3);
    else if (ph < 0.5) open = 1;
    else if (ph < 0.8) open = 1 - smooth((ph - 0.5) / 0.3), hop = std::sin(kPi * (ph - 0.5) / 0.3);
    else open = 0;
    const double arm = 0.5 - 0.5 * std::cos(2 * kPi * std::min(1.0, ph / 0.8 * 1.0));
    Pose& p = poses[k];
    p.root.y() = kStandHeight + 0.06 * hop - 0.03 * open;
    for (int i = 0; i < 2; ++i) {
      FootPose& f = p.foot[i];
      f.toe += lateral * (side_sign(i) * width * open);
      f.toe.y() = kToeHeight + 0.05 * hop;
      f.pitch = flat_pitch(i) + 0.5 * hop;
      f.planted = hop < 1e-9;
      arm_dirs(i, 0.15 + 2.75 * arm, 0.15, 0.25, 0.0, &p.upper[i], &p.fore[i]);
    }
  }
  return poses;
}

std::vector<Pose> gen_bow(const ActionParams& a, int n, const State& st) {
  std::vector<Pose> poses = standing(n, st);
  const double angle = 0.5 + 0.8 * a.amplitude;
  const double down = 0.8 / a.speed, hold = 0.8, period = 2 * down + hold + 0.3;
  const double t0 = centred_start(n, period * a.repetitions);
  const Vector3d fwd = heading_dir(st.yaw);
  for (int k = 0; k < n; ++k) {
    const double t = frame_time(k);
    const double u = t - t0;
    if (u < 0 || u > period * a.repetitions) continue;
    const double ph = std::fmod(u, period);
    const double w = ph < down ? smooth(ph / down)
                     : ph < down + hold ? 1.0
                     : smooth(1 - (ph - down - hold) / down);
    Pose& p = poses[k];
    p.spine_pitch = 0.75 * angle * w;
    p.pelvis_pitch = 0.25 * angle * w;
    p.head_pitch = 0.3 * w;
    p.root -= fwd * (0.08 * angle * w);
    for (int i = 0; i < 2; ++i)
      arm_flex_abd(i, -0.85 * angle * w, 0.1, 0.25, 0.0, &p.upper[i], &p.fore[i]);
  }
  return poses;
}

// Hands from rest to a pose and back: 0 -> 1 over `ramp` after t0, 1 -> 0 before t1.
double hold_weight(double t, double t0, double t1, double ramp) { return window(t, t0, t1, ramp); }

void arm_to_target(int i, const Vector3d& wrist, const Vector3d& pole, Vector3d* upper, Vector3d* fore) {
  const Vector3d shoulder = mirror_x(kDirCollar, i).normalized() * bone(kCollar[i]) +
                            mirror_x(kDirShoulder, i).normalized() * bone(kShoulder[i]);
  Vector3d w = wrist;
  const Vector3d elbow = two_bone(shoulder, &w, bone(kElbow[i]), bone(kWrist[i]), pole);
  *upper = (elbow - shoulder).normalized();
  *fore = (w - elbow).normalized();
}

std::vector<Pose> gen_clap(const ActionParams& a, int n, const State& st) {
  std::vector<Pose> poses = standing(n, st);
  const double rate = 2.2 * a.speed;  // claps per second
  const double raise = 0.5;
  const double active = a.repetitions / rate;
  const double t0 = centred_start(n, active + 2 * raise);
  const double t1 = t0 + active + 2 * raise;
  const bool overhead = a.variant == 1;
  for (int k = 0; k < n; ++k) {
    const double t = frame_time(k);
    const double w = hold_weight(t, t0, t1, raise);
    if (w <= 0) continue;
    const double u = clamp01((t - t0 - raise) * rate);
    // gap: 0.3 m open, 0.05 m when the hands meet, once per clap.
    const double gap = 0.05 + 0.25 * (0.5 + 0.5 * std::cos(2 * kPi * u * a.repetitions));
    Pose& p = poses[k];
    for (int i = 0; i < 2; ++i) {
      const double s = side_sign(i);
      Vector3d target = overhead ? Vector3d(s * gap / 2, 0.62, 0.12) : Vector3d(s * gap / 2, -0.05, 0.36);
      Vector3d up, fo;
      arm_to_target(i, target, Vector3d(s * 0.7, -0.6, -0.3), &up, &fo);
      blend_arm(p, i, up, fo, w);
    }
  }
  return poses;
}

std::vector<Pose> gen_stretch(const ActionParams& a, int n, const State& st) {
  std::vector<Pose> poses = standing(n, st);
  const double raise = 0.8 / a.speed;
  const double t0 = 0.3, t1 = frame_time(n - 1) - 0.3;
  for (int k = 0; k < n; ++k) {
    const double t = frame_time(k);
    const double w = hold_weight(t, t0, t1, raise);
    if (w <= 0) continue;
    Pose& p = poses[k];
    for (int i = 0; i < 2; ++i) {
      Vector3d up, fo;
      if (a.variant == 2)
        arm_dirs(i, 1.55, 0.0, 0.05, 0.0, &up, &fo);
      else
        arm_dirs(i, 2.85 + 0.15 * a.amplitude, 0.35, 0.1, 0.0, &up, &fo);
      blend_arm(p, i, up, fo, w);
    }
    p.spine_pitch = -0.12 * w;
    p.head_pitch = -0.25 * w;
    if (a.variant == 1) {
      // Lean to the lead side, then the other, repetitions times.
      const double mid0 = t0 + raise, span = std::max(0.5, t1 - raise - mid0);
      const double u = clamp01((t - mid0) / span);
      p.spine_roll = a.lead * (0.25 + 0.2 * a.amplitude) * std::sin(2 * kPi * u * a.repetitions) *
                     window(u, 0, 1, 0.1);
      p.spine_pitch = -0.05 * w;
    } else {
      // Rise on the toes a little while the arms are up.
      for (int i = 0; i < 2; ++i) p.foot[i].pitch += 0.35 * a.amplitude * w;
      p.root.y() += 0.035 * a.amplitude * w;
    }
  }
  return poses;
}

std::vector<Pose> gen_wave(const ActionParams& a, int n, const State& st) {
  std::vector<Pose> poses = standing(n, st);
  const int i = a.family == Family::kWaveLeft ? 0 : 1;
  const double freq = 1.6 * a.speed;
  const double raise = 0.5;
  const double active = a.repetitions / freq;
  const double t0 = centred_start(n, active + 2 * raise), t1 = t0 + active + 2 * raise;
  const double amp = 0.3 + 0.3 * a.amplitude;
  for (int k = 0; k < n; ++k) {
    const double t = frame_time(k);
    const double w = hold_weight(t, t0, t1, raise);
    if (w <= 0) continue;
    const double u = clamp01((t - t0 - raise) * freq);
    Vector3d up, fo;
    const double elev = a.variant == 1 ? 2.7 : 1.95;
    arm_dirs(i, elev, 0.35, 1.2 + amp * std::sin(2 * kPi * u), a.variant == 1 ? 0.6 : 1.5, &up, &fo);
    Pose& p = poses[k];
    blend_arm(p, i, up, fo, w);
    p.spine_roll = -side_sign(i) * 0.05 * w;
  }
  return poses;
}

std::vector<Pose> gen_raise(const ActionParams& a, int n, const State& st) {
  std::vector<Pose> poses = standing(n, st);
  bool use[2] = {a.family != Family::kRaiseRightArm, a.family != Family::kRaiseLeftArm};
  const double move = 0.6 / a.speed, hold = 0.7;
  const double period = 2 * move + hold + 0.2;
  const double t0 = centred_start(n, period * a.repetitions);
  const double elev = 1.35 + 0.35 * a.amplitude;
  for (int k = 0; k < n; ++k) {
    const double t = frame_time(k);
    const double u = t - t0;
    if (u < 0 || u > period * a.repetitions) continue;
    const double ph = std::fmod(u, period);
    const double w = ph < move ? smooth(ph / move)
                     : ph < move + hold ? 1.0
                     : smooth(1 - (ph - move - hold) / move);
    Pose& p = poses[k];
    for (int i = 0; i < 2; ++i) {
      if (!use[i]) continue;
      Vector3d up, fo;
      if (a.variant == 0) arm_dirs(i, elev, kPi / 2 - 0.1, 0.1, 0.0, &up, &fo);
      else if (a.variant == 1) arm_dirs(i, elev, 0.0, 0.05, 0.0, &up, &fo);
      else arm_dirs(i, 2.9, 0.4, 0.1, 0.0, &up, &fo);
      blend_arm(p, i, up, fo, w);
    }
  }
  return poses;
}

// Shifts the weight over foot `stance` with weight w in [0, 1].
void weight_shift(Pose& p, const State& st, int stance, double w) {
  const Vector3d toward = st.foot[stance].toe - st.foot[1 - stance].toe;
  Vector3d lat = toward - toward.dot(heading_dir(st.yaw)) * heading_dir(st.yaw);
  lat.y() = 0;
  p.root += lat * (0.42 * w);
  p.pelvis_roll = -side_sign(stance) * 0.06 * w;
  p.spine_roll = side_sign(stance) * 0.1 * w;
}

std::vector<Pose> gen_kick(const ActionParams& a, int n, const State& st) {
  std::vector<Pose> poses = standing(n, st);
  const int i = a.family == Family::kKickLeft ? 0 : 1;  // kicking leg
  const int stance = 1 - i;
  const double shift = 0.4, chamber = 0.25 / a.speed, extend = 0.15 / a.speed;
  const double retract = 0.25 / a.speed, lower = 0.3;
  const double one = chamber + extend + retract + lower + 0.15;
  const double t0 = centred_start(n, 2 * shift + one * a.repetitions);
  const double ka = t0 + shift, t1 = ka + one * a.repetitions;
  const double height = 0.35 + 0.45 * a.amplitude, reach = 0.5 + 0.15 * a.amplitude;
  const Vector3d fwd = heading_dir(st.yaw);
  const FootPose rest = st.foot[i];
  for (int k = 0; k < n; ++k) {
    const double t = frame_time(k);
    const double w = window(t, t0, t1 + shift, shift);
    if (w <= 0) continue;
    Pose& p = poses[k];
    weight_shift(p, st, stance, w);
    const double u = t - ka;
    if (u < 0 || u >= one * a.repetitions) continue;
    const double ph = std::fmod(u, one);
    Vector3d base = rest.toe;
    base.y() = 0;
    Vector3d chamber_pos = base + fwd * 0.25 + Vector3d(0, 0.3 + 0.3 * height, 0);
    Vector3d kick_pos = base + fwd * reach + Vector3d(0, height, 0);
    Vector3d toe;
    double pitch, lean = 0;
    if (ph < chamber) {
      const double e = smooth(ph / chamber);
      toe = lerp(rest.toe, chamber_pos, e);
      pitch = lerp(flat_pitch(i), 0.6, e);
    } else if (ph < chamber + extend) {
      const double e = smooth((ph - chamber) / extend);
      toe = lerp(chamber_pos, kick_pos, e);
      pitch = lerp(0.6, -0.2 - 0.5 * a.amplitude, e);
      lean = e;
    } else if (ph < chamber + extend + retract) {
      const double e = smooth((ph - chamber - extend) / retract);
      toe = lerp(kick_pos, chamber_pos, e);
      pitch = lerp(-0.2 - 0.5 * a.amplitude, 0.6, e);
      lean = 1 - e;
    } else if (ph < chamber + extend + retract + lower) {
      const double e = smooth((ph - chamber - extend - retract) / lower);
      toe = lerp(chamber_pos, rest.toe, e);
      pitch = lerp(0.6, flat_pitch(i), e);
    } else {
      toe = rest.toe;
      pitch = flat_pitch(i);
    }
    FootPose& f = p.foot[i];
    f.toe = toe;
    f.pitch = pitch;
    f.yaw = st.yaw;
    f.planted = (toe - rest.toe).norm() < 1e-9;
    p.spine_pitch = -0.25 * lean * a.amplitude;
    Vector3d up, fo;
    arm_flex_abd(stance, 0.5 * lean + 0.3, 0.5, 0.6, 0.0, &up, &fo);
    blend_arm(p, stance, up, fo, w);
    arm_flex_abd(i, -0.3 * lean, 0.5, 0.5, 0.0, &up, &fo);
    blend_arm(p, i, up, fo, w);
  }
  return poses;
}

std::vector<Pose> gen_stand_one_leg(const ActionParams& a, int n, const State& st) {
  std::vector<Pose> poses = standing(n, st);
  const int stance = a.family == Family::kStandLeftLeg ? 0 : 1;
  const int i = 1 - stance;  // lifted leg
  const double shift = 0.5, lift = 0.5 / a.speed;
  const double t0 = 0.3, t1 = frame_time(n - 1) - 0.3;
  const Vector3d fwd = heading_dir(st.yaw);
  const FootPose rest = st.foot[i];
  const double height = 0.25 + 0.2 * a.amplitude;
  for (int k = 0; k < n; ++k) {
    const double t = frame_time(k);
    const double w = window(t, t0, t1, shift);
    if (w <= 0) continue;
    Pose& p = poses[k];
    weight_shift(p, st, stance, w);
    p.root += rot_y(st.yaw) * Vector3d::UnitX() * (0.012 * std::sin(2 * kPi * 0.6 * t) * w);
    const double e = window(t, t0 + shift, t1 - shift, lift);
    FootPose& f = p.foot[i];
    Vector3d target = rest.toe;
    if (a.variant == 0) target += fwd * 0.22 + Vector3d(0, height, 0);
    else target += -fwd * 0.3 + Vector3d(0, height, 0);
    f.toe = lerp(rest.toe, target, e);
    f.pitch = lerp(flat_pitch(i), a.variant == 0 ? 0.7 : 1.1, e);
    f.planted = e <= 0;
    for (int j = 0; j < 2; ++j) {
      Vector3d up, fo;
      arm_dirs(j, 0.35 + 0.6 * a.amplitude, 0.2, 0.3, 0.0, &up, &fo);
      blend_arm(p, j, up, fo, w);
    }
  }
  return poses;
}

std::vector<Pose> gen_action(const ActionParams& a, int n, const State& st) {
  switch (a.family) {
    case Family::kWalk: case Family::kJog: case Family::kWalkBackward:
    case Family::kSideStepLeft: case Family::kSideStepRight: case Family::kTurnLeft:
    case Family::kTurnRight: case Family::kCircleClockwise: case Family::kCircleCounterclockwise:
    case Family::kStepOver:
      return gen_locomotion(a, n, st);
    case Family::kJump: return gen_jump(a, n, st);
    case Family::kSquat: return gen_squat(a, n, st);
    case Family::kJumpingJacks: return gen_jumping_jacks(a, n, st);
    case Family::kBow: return gen_bow(a, n, st);
    case Family::kClap: return gen_clap(a, n, st);
    case Family::kStretch: return gen_stretch(a, n, st);
    case Family::kWaveLeft: case Family::kWaveRight: return gen_wave(a, n, st);
    case Family::kRaiseLeftArm: case Family::kRaiseRightArm: case Family::kRaiseBothArms:
      return gen_raise(a, n, st);
    case Family::kKickLeft: case Family::kKickRight: return gen_kick(a, n, st);
    case Family::kStandLeftLeg: case Family::kStandRightLeg: return gen_stand_one_leg(a, n, st);
    case Family::kCombo: break;
  }
  throw Error("generate_joints: an action cannot be a combo");
}

State end_state(const Pose& p) {
  State s;
  s.root = p.root;
  s.yaw = p.yaw;
  for (int i = 0; i < 2; ++i) {
    s.foot[i] = p.foot[i];
    s.foot[i].pitch = flat_pitch(i);
    s.foot[i].toe.y() = kToeHeight;
    s.foot[i].planted = true;
  }
  return s;
}

}  // namespace

double action_min_seconds(const ActionParams& a) {
  switch (a.family) {
    case Family::kJump: return jump_seconds(a) * a.repetitions + 0.4;
    case Family::kSquat: return 2.0 / a.speed * a.repetitions + 0.4;
    case Family::kJumpingJacks: return 0.95 / a.speed * a.repetitions + 0.4;
    case Family::kBow: return (1.6 / a.speed + 1.1) * a.repetitions + 0.3;
    case Family::kClap: return a.repetitions / (2.2 * a.speed) + 1.4;
    case Family::kWaveLeft: case Family::kWaveRight: return a.repetitions / (1.6 * a.speed) + 1.4;
    case Family::kRaiseLeftArm: case Family::kRaiseRightArm: case Family::kRaiseBothArms:
      return (1.2 / a.speed + 0.9) * a.repetitions + 0.3;
    case Family::kKickLeft: case Family::kKickRight:
      return (0.95 / a.speed + 0.15) * a.repetitions + 1.3;
    case Family::kStandLeftLeg: case Family::kStandRightLeg: return 2.5;
    case Family::kStretch: return 2.5 + (a.variant == 1 ? 1.0 * a.repetitions : 0.0);
    case Family::kTurnLeft: case Family::kTurnRight: return 2.0 + 0.5 * a.angle;
    default: return 2.0;
  }
}

DoubleArray generate_joints(const ClipSpec& spec) {
  if (spec.actions.empty() || spec.actions.size() > 2)
    throw Error("generate_joints: expected 1 or 2 actions, got " + std::to_string(spec.actions.size()));
  for (const auto& a : spec.actions) a.validate();
  const int n_total = spec.n_frames();
  std::vector<Pose> poses;
  State st = initial_state();
  for (size_t k = 0; k < spec.actions.size(); ++k) {
    const bool last = k + 1 == spec.actions.size();
    // Each action ends at rest; the pose after its last frame starts the next action.
    const int n_act = last ? n_total - static_cast<int>(poses.size())
                           : frames_of(spec.actions[k].seconds) + 1;
    std::vector<Pose> part = gen_action(spec.actions[k], std::max(2, n_act), st);
    if (!last) {
      st = end_state(part.back());
      part.pop_back();
    }
    poses.insert(poses.end(), part.begin(), part.end());
  }
  poses.resize(n_total, poses.back());
  enforce_reach(poses);

  // Positions -> HumanML3D local rotations (rotation of the bone that ends at j, chained per
  // kinematic chain from the root rotation) -> forward kinematics.
  const Skeleton& sk = skel();
  const int J = sk.n_joints;
  DoubleArray local({n_total, J, 4});
  DoubleArray root({n_total, 3});
  std::vector<Vector3d> pos(J);
  for (int t = 0; t < n_total; ++t) {
    Quaterniond pelvis;
    solve_pose(poses[t], pos.data(), &pelvis);
    std::vector<Quaterniond> q(J, Quaterniond::Identity());
    q[0] = pelvis;
    for (const auto& chain : sk.chains) {
      Quaterniond prev = pelvis;
      for (size_t c = 1; c < chain.size(); ++c) {
        const int b = chain[c], a = chain[c - 1];
        const Quaterniond g = qbetween(sk.raw_offsets[b], pos[b] - pos[a]);
        q[b] = prev.conjugate() * g;
        prev = g;
      }
    }
    for (int j = 0; j < J; ++j) {
      double* d = local.ptr() + (static_cast<int64_t>(t) * J + j) * 4;
      d[0] = q[j].w(); d[1] = q[j].x(); d[2] = q[j].y(); d[3] = q[j].z();
    }
    for (int c = 0; c < 3; ++c) root.ptr()[t * 3 + c] = pos[0][c];
  }
  return forward_kinematics(sk, local, root);
}

}  // namespace synth
}  // namespace motion

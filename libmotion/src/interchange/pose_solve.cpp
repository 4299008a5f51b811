#include "motion/interchange/pose_solve.h"

#include <fmt/format.h>

#include <Eigen/SVD>
#include <cmath>

#include "motion/core/error.h"

namespace motion {
namespace {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

constexpr double kEps = 1e-9;
// A limb whose bend (|sin| of the angle between its two bones) is below this is "straight":
// its plane does not define the twist, and the previous frame's twist is continued.
constexpr double kStraight = 2e-2;

// Twist rules, by joint role (see the header).
enum class Role { kLeaf, kBranch, kHingeUpper, kHingeLower, kTwistRef, kMinimal };

struct JointRule {
  Role role = Role::kMinimal;
  int child = -1;                               // the single child
  std::vector<std::pair<int, int>> ref_pairs;   // kTwistRef: x target = sum unit(p_a - p_b)
};

std::vector<std::vector<int>> children_of(const Skeleton& s) {
  std::vector<std::vector<int>> ch(static_cast<size_t>(s.n_joints));
  for (int j = 1; j < s.n_joints; ++j) ch[static_cast<size_t>(s.parents[j])].push_back(j);
  return ch;
}


// The left/right hip and collar joints: the pelvis's and the upper branch joint's children on
// the x axis. Found from the raw offsets so that KIT and t2m share the code.
struct SideJoints {
  int l_hip = -1, r_hip = -1, l_collar = -1, r_collar = -1;
};

SideJoints side_joints(const Skeleton& s, const std::vector<std::vector<int>>& ch) {
  SideJoints sj;
  int upper_branch = -1;
  for (int j = 1; j < s.n_joints; ++j)
    if (ch[j].size() >= 2) upper_branch = j;
  for (int c : ch[0]) {
    if (s.raw_offsets[c].x() > 0.5) sj.l_hip = c;
    if (s.raw_offsets[c].x() < -0.5) sj.r_hip = c;
  }
  if (upper_branch >= 0)
    for (int c : ch[upper_branch]) {
      if (s.raw_offsets[c].x() > 0.5) sj.l_collar = c;
      if (s.raw_offsets[c].x() < -0.5) sj.r_collar = c;
    }
  return sj;
}

std::vector<JointRule> joint_rules(const Skeleton& s) {
  const auto ch = children_of(s);
  const SideJoints sj = side_joints(s, ch);
  std::vector<JointRule> rules(static_cast<size_t>(s.n_joints));
  for (int j = 0; j < s.n_joints; ++j) {
    auto& r = rules[j];
    if (ch[j].empty()) { r.role = Role::kLeaf; continue; }
    if (ch[j].size() >= 2) { r.role = Role::kBranch; continue; }
    r.child = ch[j][0];
    const bool child_has_one = ch[r.child].size() == 1;
    // Limb chains: a bone pointing sideways or down from a hip/collar start.
    const int p = s.parents[j];
    const bool is_hip = (j == sj.l_hip || j == sj.r_hip);
    const bool is_shoulder = p >= 0 && (p == sj.l_collar || p == sj.r_collar);
    const bool parent_upper = p >= 0 && (p == sj.l_hip || p == sj.r_hip ||
                                         (s.parents[p] >= 0 && (s.parents[p] == sj.l_collar ||
                                                                 s.parents[p] == sj.r_collar)));
    if ((is_hip || is_shoulder) && child_has_one) {
      r.role = Role::kHingeUpper;
    } else if (parent_upper && !is_shoulder && !is_hip) {
      r.role = Role::kHingeLower;
    } else if (p == 0 && sj.l_hip >= 0 && sj.r_hip >= 0) {
      r.role = Role::kTwistRef;  // spine1: the hip line
      r.ref_pairs = {{sj.l_hip, sj.r_hip}};
    } else if (p >= 0 && s.parents[p] == 0 && sj.l_collar >= 0 && sj.l_hip >= 0) {
      r.role = Role::kTwistRef;  // spine2: between the hip and shoulder lines
      r.ref_pairs = {{sj.l_hip, sj.r_hip}, {sj.l_collar, sj.r_collar}};
    } else {
      r.role = Role::kMinimal;
    }
  }
  return rules;
}

Vec3 unit(const Vec3& v) {
  const double n = v.norm();
  return n > kEps ? Vec3(v / n) : Vec3::Zero();
}

// Component of v perpendicular to the unit vector d, normalized (zero if degenerate).
Vec3 perp_unit(const Vec3& v, const Vec3& d) { return unit(v - v.dot(d) * d); }

// Any unit vector perpendicular to d.
Vec3 any_perp(const Vec3& d) {
  const Vec3 a = std::abs(d.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY();
  return unit(a - a.dot(d) * d);
}

// The rotation taking o to d exactly and x_rest (perpendicular to o) as close as possible to
// x_target. o, d unit; x_target is projected.
Mat3 frame_rotation(const Vec3& o, const Vec3& x_rest, const Vec3& d, const Vec3& x_target) {
  Mat3 a, b;
  const Vec3 xr = perp_unit(x_rest, o);
  const Vec3 xt = perp_unit(x_target, d);
  a.col(0) = o;
  a.col(1) = xr;
  a.col(2) = o.cross(xr);
  b.col(0) = d;
  b.col(1) = xt;
  b.col(2) = d.cross(xt);
  return b * a.transpose();
}

// Shortest-arc rotation taking unit a to unit b; falls back to `fallback` when opposite.
Mat3 swing(const Vec3& a, const Vec3& b, bool* degenerate) {
  const double c = a.dot(b);
  *degenerate = c < -1.0 + 1e-6;
  if (*degenerate) return Mat3::Identity();
  return Eigen::Quaterniond::FromTwoVectors(a, b).toRotationMatrix();
}

// Best rotation R with R * o_i ~ d_i (Kabsch on directions).
Mat3 kabsch(const std::vector<Vec3>& o, const std::vector<Vec3>& d) {
  Mat3 h = Mat3::Zero();
  for (size_t i = 0; i < o.size(); ++i) h += unit(d[i]) * unit(o[i]).transpose();
  Eigen::JacobiSVD<Mat3> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Mat3 corr = Mat3::Identity();
  corr(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1.0 : 1.0;
  return svd.matrixU() * corr * svd.matrixV().transpose();
}

Vec3 joint_at(const DoubleArray& joints, int64_t t, int j, int n_joints) {
  const double* p = joints.ptr() + (t * n_joints + j) * 3;
  return Vec3(p[0], p[1], p[2]);
}

void check_input(const Skeleton& skel, const DoubleArray& joints, const char* what) {
  if (joints.ndim() != 3 || joints.dim(1) != skel.n_joints || joints.dim(2) != 3 || joints.dim(0) < 1)
    throw Error(fmt::format("{}: expected joints [T, {}, 3] with T >= 1, got {}", what, skel.n_joints,
                            shape_str(joints.shape)));
  for (size_t i = 0; i < joints.data.size(); ++i)
    if (!std::isfinite(joints.data[i]))
      throw Error(fmt::format("{}: non-finite value {} at frame {}, joint {}", what, joints.data[i],
                              static_cast<int64_t>(i / 3) / skel.n_joints,
                              static_cast<int64_t>(i / 3) % skel.n_joints));
}

// Bending-plane normal u x l of a two-bone limb, and whether it is well defined.
Vec3 bend_normal(const Vec3& u, const Vec3& l, bool* ok) {
  const Vec3 n = u.cross(l);
  *ok = n.norm() > kStraight;
  return unit(n);
}

}  // namespace

RestPose make_rest_pose(const Skeleton& skel, const DoubleArray& joints, RestPoseKind kind) {
  check_input(skel, joints, "rest pose");
  const int nj = skel.n_joints;
  const auto ch = children_of(skel);
  const auto rules = joint_rules(skel);
  RestPose rest;
  rest.offsets.assign(static_cast<size_t>(nj), Vec3::Zero());
  rest.hinge_axis.assign(static_cast<size_t>(nj), Vec3::Zero());
  auto p0 = [&](int j) { return joint_at(joints, 0, j, nj); };

  if (kind == RestPoseKind::kFirstFrame) {
    for (int j = 1; j < nj; ++j) rest.offsets[j] = p0(j) - p0(skel.parents[j]);
  } else {
    const SideJoints sj = side_joints(skel, ch);
    for (int j = 1; j < nj; ++j) {
      Vec3 dir = skel.raw_offsets[j];
      // Arms out sideways: every bone below a collar points along the collar's x direction.
      for (int a = skel.parents[j]; a > 0; a = skel.parents[a])
        if (a == sj.l_collar || a == sj.r_collar) {
          dir = Vec3(skel.raw_offsets[a].x() > 0 ? 1.0 : -1.0, 0, 0);
          break;
        }
      rest.offsets[j] = dir * skel.bone_lengths[j];
    }
    // Branch joints keep the clip's own rigid child geometry, in a canonical orientation
    // (x along the left-right line of the children, y along the up child).
    for (int j = 0; j < nj; ++j) {
      if (rules[j].role != Role::kBranch) continue;
      Vec3 across = Vec3::Zero(), up = Vec3::Zero();
      for (int c : ch[j]) {
        const Vec3 v = p0(c) - p0(j);
        if (skel.raw_offsets[c].x() > 0.5) across += v;
        else if (skel.raw_offsets[c].x() < -0.5) across -= v;
        else up += v;
      }
      Vec3 x = unit(across);
      if (x.isZero()) continue;
      Vec3 y = perp_unit(up, x);
      if (y.isZero()) continue;
      Mat3 canon;
      canon.col(0) = x;
      canon.col(1) = y;
      canon.col(2) = x.cross(y);
      for (int c : ch[j]) {
        const Vec3 v = p0(c) - p0(j);
        rest.offsets[c] = canon.transpose() * unit(v) * skel.bone_lengths[c];
      }
    }
  }

  // Rest-frame twist axes.
  for (int j = 0; j < nj; ++j) {
    const auto& r = rules[j];
    if (r.role == Role::kHingeUpper || r.role == Role::kHingeLower) {
      const int top = r.role == Role::kHingeUpper ? j : skel.parents[j];
      const int mid = r.role == Role::kHingeUpper ? r.child : j;
      const int low = r.role == Role::kHingeUpper ? ch[r.child][0] : r.child;
      const Vec3 u = unit(rest.offsets[mid]), l = unit(rest.offsets[low]);
      bool ok = false;
      Vec3 n = bend_normal(u, l, &ok);
      if (!ok) {
        // Straight in the rest pose: the axis of natural flexion. Legs bend the shin back (-Z),
        // arms bend the forearm forward (+Z).
        const SideJoints sj = side_joints(skel, ch);
        const bool leg = top == sj.l_hip || top == sj.r_hip;
        const Vec3 flex = leg ? Vec3(0, 0, -1) : Vec3(0, 0, 1);
        n = bend_normal(u, unit(u + flex), &ok);
        if (!ok) n = any_perp(u);
      }
      rest.hinge_axis[j] = n;
    } else if (r.role == Role::kTwistRef) {
      Vec3 x = Vec3::Zero();
      if (kind == RestPoseKind::kFirstFrame)
        for (auto [a, b] : r.ref_pairs) x += unit(p0(a) - p0(b));
      else
        x = Vec3::UnitX();
      const Vec3 o = unit(rest.offsets[r.child]);
      Vec3 xr = perp_unit(x, o);
      rest.hinge_axis[j] = xr.isZero() ? any_perp(o) : xr;
    }
  }
  return rest;
}

PoseTrack solve_pose(const Skeleton& skel, const RestPose& rest, const DoubleArray& joints) {
  check_input(skel, joints, "solve_pose");
  const int nj = skel.n_joints;
  const int64_t nt = joints.dim(0);
  if (static_cast<int>(rest.offsets.size()) != nj)
    throw Error(fmt::format("solve_pose: rest pose has {} joints, skeleton '{}' has {}",
                            rest.offsets.size(), skel.name, nj));
  const auto ch = children_of(skel);
  const auto rules = joint_rules(skel);
  PoseTrack track;
  track.root_pos = DoubleArray({nt, 3});
  track.local_rot = DoubleArray({nt, nj, 4});
  std::vector<Mat3> g(static_cast<size_t>(nj)), g_prev(static_cast<size_t>(nj), Mat3::Identity());
  std::vector<Eigen::Quaterniond> q_prev(static_cast<size_t>(nj), Eigen::Quaterniond::Identity());
  std::vector<Vec3> o_child(static_cast<size_t>(nj));
  for (int j = 0; j < nj; ++j)
    if (rules[j].child >= 0) o_child[j] = unit(rest.offsets[rules[j].child]);

  for (int64_t t = 0; t < nt; ++t) {
    auto p = [&](int j) { return joint_at(joints, t, j, nj); };
    for (int j = 0; j < nj; ++j) {
      const int par = skel.parents[j];
      const Mat3 gp = par >= 0 ? g[par] : Mat3::Identity();
      const auto& r = rules[j];
      if (r.role == Role::kLeaf) {
        g[j] = gp;
        continue;
      }
      if (r.role == Role::kBranch) {
        std::vector<Vec3> o, d;
        for (int c : ch[j]) {
          o.push_back(rest.offsets[c]);
          d.push_back(p(c) - p(j));
        }
        g[j] = kabsch(o, d);
        continue;
      }
      const Vec3 d = unit(p(r.child) - p(j));
      const Vec3& o = o_child[j];
      if (d.isZero()) {  // coincident joints: keep the previous orientation
        g[j] = t > 0 ? g_prev[j] : gp;
        continue;
      }
      // Minimal twist relative to the parent; the reference for every fallback.
      bool opposite = false;
      const Mat3 sw = swing(gp * o, d, &opposite);
      Mat3 minimal = sw * gp;
      if (opposite) {
        const Vec3 x_prev = (t > 0 ? g_prev[j] : gp) * any_perp(o);
        minimal = frame_rotation(o, any_perp(o), d, x_prev);
      }
      // Reference axis for continuity: last frame's axis (frame 0: the minimal twist's).
      const Vec3 x_ref = t > 0 ? Vec3(g_prev[j] * rest.hinge_axis[j]) : Vec3(minimal * rest.hinge_axis[j]);
      if (r.role == Role::kMinimal) {
        g[j] = minimal;
        continue;
      }
      Vec3 x_target = Vec3::Zero();
      double weight = 0;  // how well the geometry defines the twist, 0..1
      if (r.role == Role::kHingeUpper || r.role == Role::kHingeLower) {
        const Vec3 u = r.role == Role::kHingeUpper ? d : unit(p(j) - p(par));
        const Vec3 l = r.role == Role::kHingeUpper ? unit(p(ch[r.child][0]) - p(r.child)) : d;
        const Vec3 n = u.cross(l);
        // The bend plane is ill-conditioned near a straight limb: fade from the plane normal to
        // the previous axis as the bend goes below ~15 degrees. A limb that bends "backwards"
        // keeps its hinge axis (a negative bend angle) instead of flipping it.
        weight = std::clamp((n.norm() - kStraight) / (0.25 - kStraight), 0.0, 1.0);
        x_target = unit(n);
        if (x_target.dot(x_ref) < 0) x_target = -x_target;
      } else if (r.role == Role::kTwistRef) {
        for (auto [a, b] : r.ref_pairs) x_target += unit(p(a) - p(b));
        const double len = perp_unit(x_target, d).norm() > 0 ? (x_target - x_target.dot(d) * d).norm() : 0.0;
        weight = std::clamp((len - 0.1) / 0.4, 0.0, 1.0);
        x_target = unit(x_target);
      }
      const Vec3 blended = weight * perp_unit(x_target, d) + (1.0 - weight) * perp_unit(x_ref, d);
      g[j] = frame_rotation(o, rest.hinge_axis[j], d, blended.norm() > 1e-6 ? blended : x_ref);
    }
    const Vec3 root = p(0);
    for (int k = 0; k < 3; ++k) track.root_pos.data[static_cast<size_t>(t * 3 + k)] = root[k];
    for (int j = 0; j < nj; ++j) {
      const int par = skel.parents[j];
      const Mat3 local = par >= 0 ? Mat3(g[par].transpose() * g[j]) : g[j];
      Eigen::Quaterniond q(local);
      q.normalize();
      if (t > 0 && q.coeffs().dot(q_prev[j].coeffs()) < 0) q.coeffs() *= -1.0;
      else if (t == 0 && q.w() < 0) q.coeffs() *= -1.0;
      q_prev[j] = q;
      double* out = track.local_rot.ptr() + (t * nj + j) * 4;
      out[0] = q.w();
      out[1] = q.x();
      out[2] = q.y();
      out[3] = q.z();
    }
    g_prev = g;
  }
  return track;
}

DoubleArray fk_positions(const Skeleton& skel, const RestPose& rest, const PoseTrack& track) {
  const int nj = skel.n_joints;
  if (track.local_rot.ndim() != 3 || track.local_rot.dim(1) != nj || track.local_rot.dim(2) != 4)
    throw Error(fmt::format("fk_positions: expected rotations [T, {}, 4], got {}", nj,
                            shape_str(track.local_rot.shape)));
  const int64_t nt = track.local_rot.dim(0);
  if (track.root_pos.ndim() != 2 || track.root_pos.dim(0) != nt || track.root_pos.dim(1) != 3)
    throw Error(fmt::format("fk_positions: expected root positions [{}, 3], got {}", nt,
                            shape_str(track.root_pos.shape)));
  DoubleArray out({nt, nj, 3});
  std::vector<Mat3> g(static_cast<size_t>(nj));
  std::vector<Vec3> pos(static_cast<size_t>(nj));
  for (int64_t t = 0; t < nt; ++t) {
    for (int j = 0; j < nj; ++j) {
      const double* q = track.local_rot.ptr() + (t * nj + j) * 4;
      const Mat3 local = Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized().toRotationMatrix();
      const int par = skel.parents[j];
      if (par < 0) {
        g[j] = local;
        const double* r = track.root_pos.ptr() + t * 3;
        pos[j] = Vec3(r[0], r[1], r[2]);
      } else {
        g[j] = g[par] * local;
        pos[j] = pos[par] + g[par] * rest.offsets[j];
      }
      for (int k = 0; k < 3; ++k) out.data[static_cast<size_t>((t * nj + j) * 3 + k)] = pos[j][k];
    }
  }
  return out;
}

double max_rotation_jump_deg(const PoseTrack& track, int* at_frame, int* at_joint) {
  const int64_t nt = track.local_rot.dim(0);
  const int nj = static_cast<int>(track.local_rot.dim(1));
  double worst = 0;
  for (int64_t t = 1; t < nt; ++t)
    for (int j = 0; j < nj; ++j) {
      const double* a = track.local_rot.ptr() + ((t - 1) * nj + j) * 4;
      const double* b = track.local_rot.ptr() + (t * nj + j) * 4;
      const double dot = std::min(1.0, std::abs(a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]));
      const double ang = 2.0 * std::acos(dot) * 180.0 / M_PI;
      if (ang > worst) {
        worst = ang;
        if (at_frame) *at_frame = static_cast<int>(t);
        if (at_joint) *at_joint = j;
      }
    }
  return worst;
}

}  // namespace motion

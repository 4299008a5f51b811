#include "motion/core/skeleton.h"

#include <fmt/format.h>

#include <array>
#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include "internal.h"
#include "motion/core/error.h"

namespace motion {

using detail::load3;
using detail::Quat;
using detail::store3;
using detail::V3;

namespace {

std::vector<int> parents_from_chains(int n, const std::vector<std::vector<int>>& chains) {
  std::vector<int> parents(n, 0);
  parents[0] = -1;
  for (const auto& c : chains)
    for (size_t i = 1; i < c.size(); ++i) parents[c[i]] = c[i - 1];
  return parents;
}

// A skeleton's dataset constants, one table per dataset. make_skeleton derives the rest
// (n_joints, parents) and validates, so both skeletons are built by the same code. The tables
// are returned by functions, not held in globals, so Skeleton::t2m() and kit() work during
// another file's static initialisation.
struct SkeletonSpec {
  const char* name;
  std::vector<std::string> joint_names;
  std::vector<std::array<int, 3>> raw_offsets;  // unit rest directions parent -> joint
  std::vector<double> bone_lengths;
  std::vector<std::vector<int>> chains;
  std::array<int, 4> face_joints;
  std::array<int, 2> foot_left;
  std::array<int, 2> foot_right;
  std::array<int, 2> leg_idx;  // leg_idx1, leg_idx2
  std::vector<std::pair<int, int>> mirror_pairs;
  double fps;
  double feet_threshold;
};

Skeleton make_skeleton(const SkeletonSpec& spec) {
  Skeleton s;
  s.name = spec.name;
  s.n_joints = static_cast<int>(spec.joint_names.size());
  s.joint_names = spec.joint_names;
  for (const auto& o : spec.raw_offsets) s.raw_offsets.emplace_back(o[0], o[1], o[2]);
  s.bone_lengths = spec.bone_lengths;
  s.chains = spec.chains;
  s.parents = parents_from_chains(s.n_joints, s.chains);
  s.face_joints = spec.face_joints;
  s.foot_left = spec.foot_left;
  s.foot_right = spec.foot_right;
  s.leg_idx1 = spec.leg_idx[0];
  s.leg_idx2 = spec.leg_idx[1];
  s.mirror_pairs = spec.mirror_pairs;
  s.fps = spec.fps;
  s.feet_threshold = spec.feet_threshold;
  s.validate();
  return s;
}

SkeletonSpec t2m_spec() {
  return {
      "t2m",
      {"pelvis",     "left_hip",    "right_hip",    "spine1",     "left_knee",     "right_knee",
       "spine2",     "left_ankle",  "right_ankle",  "spine3",     "left_foot",     "right_foot",
       "neck",       "left_collar", "right_collar", "head",       "left_shoulder", "right_shoulder",
       "left_elbow", "right_elbow", "left_wrist",   "right_wrist"},
      // paramUtil.py t2m_raw_offsets.
      {{0, 0, 0},  {1, 0, 0},  {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, -1, 0},
       {0, 1, 0},  {0, -1, 0}, {0, -1, 0}, {0, 1, 0}, {0, 0, 1},  {0, 0, 1},
       {0, 1, 0},  {1, 0, 0},  {-1, 0, 0}, {0, 0, 1}, {0, -1, 0}, {0, -1, 0},
       {0, -1, 0}, {0, -1, 0}, {0, -1, 0}, {0, -1, 0}},
      // Canonical HumanML3D bone lengths (spec section 2, measured from new_joints).
      {0.0,       0.1030740, 0.1098834, 0.1315682, 0.3936232, 0.3901882, 0.1431902, 0.4324330,
       0.4256434, 0.0573647, 0.1433818, 0.1494191, 0.2193601, 0.1374868, 0.1433828, 0.1030392,
       0.1316140, 0.1229844, 0.2568399, 0.2630919, 0.2660118, 0.2698765},
      {{0, 2, 5, 8, 11},
       {0, 1, 4, 7, 10},
       {0, 3, 6, 9, 12, 15},
       {9, 14, 17, 19, 21},
       {9, 13, 16, 18, 20}},
      {2, 1, 17, 16},
      {7, 10},
      {8, 11},
      {5, 8},
      {{2, 1}, {5, 4}, {8, 7}, {11, 10}, {14, 13}, {17, 16}, {19, 18}, {21, 20}},
      20.0,
      0.002,
  };
}

// KIT-ML (21 joints of the MMM model). Structure from HumanML3D's paramUtil.py
// (kit_raw_offsets, kit_kinematic_chain) and the KIT constants of the reference feature
// script (face joints [11, 16, 5, 8], feet [19, 20] / [14, 15], legs 17/18, threshold 0.05).
// Note that in KIT's rest offsets the right side is +x (t2m: left is +x).
SkeletonSpec kit_spec() {
  return {
      "kit",
      {"root",           "pelvis",      "torso",       "lower_neck",    "head",
       "right_shoulder", "right_elbow", "right_wrist", "left_shoulder", "left_elbow",
       "left_wrist",     "right_hip",   "right_knee",  "right_ankle",   "right_metatarsal",
       "right_toe",      "left_hip",    "left_knee",   "left_ankle",    "left_metatarsal",
       "left_toe"},
      {{0, 0, 0},  {0, 1, 0},  {0, 1, 0},  {0, 1, 0},  {0, 1, 0},  {1, 0, 0},  {0, -1, 0},
       {0, -1, 0}, {-1, 0, 0}, {0, -1, 0}, {0, -1, 0}, {1, 0, 0},  {0, -1, 0}, {0, -1, 0},
       {0, 0, 1},  {0, 0, 1},  {-1, 0, 0}, {0, -1, 0}, {0, -1, 0}, {0, 0, 1},  {0, 0, 1}},
      // KIT's canonical lengths come from frame 0 of KIT clip 03950, which is not available here.
      // These are chosen, symmetric, MMM-proportioned lengths in millimetres (KIT-ML's unit) for a
      // 1.75 m body; they are NOT the dataset's. Features made with them are self-consistent
      // (extraction/recovery round trips) but differ from KIT-ML's new_joint_vecs in scale-free
      // bone proportions. Replace bone_lengths from a real KIT new_joints file when one is at hand.
      {0.0,  100.0, 160.0, 200.0, 150.0, 180.0, 290.0, 250.0, 180.0, 290.0, 250.0,
       90.0, 420.0, 400.0, 60.0,  90.0,  90.0,  420.0, 400.0, 60.0,  90.0},
      {{0, 11, 12, 13, 14, 15},
       {0, 16, 17, 18, 19, 20},
       {0, 1, 2, 3, 4},
       {3, 5, 6, 7},
       {3, 8, 9, 10}},
      {11, 16, 5, 8},
      {19, 20},
      {14, 15},
      {17, 18},
      {{11, 16}, {12, 17}, {13, 18}, {14, 19}, {15, 20}, {5, 8}, {6, 9}, {7, 10}},
      12.5,
      0.05,
  };
}

}  // namespace

int Skeleton::mirror_of(int j) const {
  for (const auto& [r, l] : mirror_pairs) {
    if (r == j) return l;
    if (l == j) return r;
  }
  return j;
}

std::vector<int> Skeleton::mirror_permutation() const {
  std::vector<int> p(n_joints);
  for (int j = 0; j < n_joints; ++j) p[j] = mirror_of(j);
  return p;
}

Skeleton Skeleton::with_symmetric_lengths() const {
  Skeleton s = *this;
  s.name = name + "_symmetric";
  for (const auto& [r, l] : mirror_pairs) {
    const double m = 0.5 * (bone_lengths[r] + bone_lengths[l]);
    s.bone_lengths[r] = s.bone_lengths[l] = m;
  }
  return s;
}

void Skeleton::validate() const {
  const auto bad = [&](const std::string& msg) {
    throw Error(fmt::format("skeleton '{}': {}", name, msg));
  };
  if (n_joints < 2) bad(fmt::format("n_joints must be >= 2, got {}", n_joints));
  const size_t n = static_cast<size_t>(n_joints);
  if (joint_names.size() != n || parents.size() != n || raw_offsets.size() != n ||
      bone_lengths.size() != n)
    bad(fmt::format("joint_names/parents/raw_offsets/bone_lengths must have {} entries, got "
                    "{}/{}/{}/{}",
                    n, joint_names.size(), parents.size(), raw_offsets.size(),
                    bone_lengths.size()));
  const auto in_range = [&](int j) { return j >= 0 && j < n_joints; };
  if (parents[0] != -1) bad("joint 0 must be the root (parent -1)");
  std::vector<int> seen(n, 0);
  seen[0] = 1;
  for (const auto& c : chains) {
    if (c.size() < 2) bad("a kinematic chain needs at least 2 joints");
    if (!in_range(c[0]) || !seen[c[0]])
      bad(fmt::format("chain starting at {} does not start at an already placed joint", c[0]));
    for (size_t i = 1; i < c.size(); ++i) {
      if (!in_range(c[i])) bad(fmt::format("chain joint {} out of range", c[i]));
      if (parents[c[i]] != c[i - 1])
        bad(fmt::format("parent of joint {} is {}, chains say {}", c[i], parents[c[i]], c[i - 1]));
      seen[c[i]] = 1;
    }
  }
  for (size_t j = 0; j < n; ++j)
    if (!seen[j]) bad(fmt::format("joint {} is in no chain", j));
  for (size_t j = 1; j < n; ++j) {
    if (std::abs(raw_offsets[j].norm() - 1.0) > 1e-12)
      bad(fmt::format("raw offset of joint {} is not a unit vector", j));
    if (!(bone_lengths[j] > 0)) bad(fmt::format("bone length of joint {} must be > 0", j));
  }
  for (int j : face_joints)
    if (!in_range(j)) bad(fmt::format("face joint {} out of range", j));
  for (int j : {foot_left[0], foot_left[1], foot_right[0], foot_right[1], leg_idx1, leg_idx2})
    if (!in_range(j) || j == 0) bad(fmt::format("foot/leg joint {} out of range", j));
  std::vector<int> paired(n, 0);
  for (const auto& [r, l] : mirror_pairs) {
    if (!in_range(r) || !in_range(l) || r == l || paired[r]++ || paired[l]++)
      bad(fmt::format("bad mirror pair ({}, {})", r, l));
  }
  for (int j = 0; j < n_joints; ++j) {
    const int m = mirror_of(j);
    Eigen::Vector3d o = raw_offsets[j];
    o.x() = -o.x();
    if ((o - raw_offsets[m]).norm() > 1e-12)
      bad(fmt::format("raw offsets of joints {} and {} are not mirror images", j, m));
    if (parents[j] >= 0 && mirror_of(parents[j]) != parents[m])
      bad(fmt::format("mirror pairs do not respect the parents of joints {} and {}", j, m));
  }
}

const Skeleton& Skeleton::t2m() {
  static const Skeleton s = make_skeleton(t2m_spec());
  return s;
}

const Skeleton& Skeleton::kit() {
  static const Skeleton s = make_skeleton(kit_spec());
  return s;
}

const Skeleton& Skeleton::by_feature_dim(int dim) {
  if (dim == t2m().feature_dim()) return t2m();
  if (dim == kit().feature_dim()) return kit();
  throw Error(fmt::format("no skeleton has feature dim {} (t2m: {}, kit: {})", dim,
                          t2m().feature_dim(), kit().feature_dim()));
}

const Skeleton& Skeleton::by_joint_count(int n) {
  if (n == t2m().n_joints) return t2m();
  if (n == kit().n_joints) return kit();
  throw Error(fmt::format("no skeleton has {} joints (t2m: {}, kit: {})", n, t2m().n_joints,
                          kit().n_joints));
}

namespace {

// The shared checks of the two forward kinematics: rotations [T, J, width] and root positions
// [T, 3]; returns the skeleton's bone offsets.
std::vector<V3> fk_offsets(const Skeleton& skel, const DoubleArray& rot, int width, const DoubleArray& root_pos,
                           const char* fn, const char* what) {
  const int J = skel.n_joints;
  if (rot.ndim() != 3 || rot.dim(1) != J || rot.dim(2) != width)
    throw Error(fmt::format("{}: expected {} [T, {}, {}], got {}", fn, what, J, width, shape_str(rot.shape)));
  const int64_t T = rot.dim(0);
  if (root_pos.ndim() != 2 || root_pos.dim(0) != T || root_pos.dim(1) != 3)
    throw Error(fmt::format("{}: expected root positions [{}, 3], got {}", fn, T, shape_str(root_pos.shape)));
  std::vector<V3> offs(J);
  for (int j = 0; j < J; ++j) {
    const Eigen::Vector3d o = skel.offset(j);
    offs[j] = {o.x(), o.y(), o.z()};
  }
  return offs;
}

}  // namespace

DoubleArray forward_kinematics(const Skeleton& skel, const DoubleArray& local_rot,
                               const DoubleArray& root_pos) {
  const int J = skel.n_joints;
  const std::vector<V3> offs =
      fk_offsets(skel, local_rot, 4, root_pos, "forward_kinematics", "local rotations");
  const int64_t T = local_rot.dim(0);
  DoubleArray out({T, J, 3});
  for (int64_t t = 0; t < T; ++t) {
    const double* q = local_rot.ptr() + t * J * 4;
    double* o = out.ptr() + t * J * 3;
    store3(o, load3(root_pos.ptr() + 3 * t));
    for (const auto& chain : skel.chains) {
      Quat R{q[0], q[1], q[2], q[3]};
      for (size_t i = 1; i < chain.size(); ++i) {
        const int b = chain[i];
        R = detail::qmul(R, Quat{q[4 * b], q[4 * b + 1], q[4 * b + 2], q[4 * b + 3]});
        store3(o + 3 * b, detail::qrot(R, offs[b]) + load3(o + 3 * chain[i - 1]));
      }
    }
  }
  return out;
}

DoubleArray forward_kinematics_cont6d(const Skeleton& skel, const DoubleArray& cont6d,
                                      const DoubleArray& root_pos) {
  const int J = skel.n_joints;
  const std::vector<V3> offs =
      fk_offsets(skel, cont6d, 6, root_pos, "forward_kinematics_cont6d", "6D rotations");
  const int64_t T = cont6d.dim(0);
  DoubleArray out({T, J, 3});
  for (int64_t t = 0; t < T; ++t) {
    const double* c = cont6d.ptr() + t * J * 6;
    double* o = out.ptr() + t * J * 3;
    store3(o, load3(root_pos.ptr() + 3 * t));
    const detail::Mat3 root = detail::cont6d_to_matrix(c);
    for (const auto& chain : skel.chains) {
      detail::Mat3 R = root;
      for (size_t i = 1; i < chain.size(); ++i) {
        const int b = chain[i];
        R = detail::matmul(R, detail::cont6d_to_matrix(c + 6 * b));
        store3(o + 3 * b, detail::matvec(R, offs[b]) + load3(o + 3 * chain[i - 1]));
      }
    }
  }
  return out;
}

DoubleArray inverse_kinematics(const Skeleton& skel, const DoubleArray& joints,
                               bool smooth_forward) {
  const int J = skel.n_joints;
  if (joints.ndim() != 3 || joints.dim(1) != J || joints.dim(2) != 3 || joints.dim(0) < 1)
    throw Error(fmt::format("inverse_kinematics: expected joints [T, {}, 3] with T >= 1, got {}", J,
                            shape_str(joints.shape)));
  const int T = static_cast<int>(joints.dim(0));
  std::vector<Quat> r(T);
  std::vector<double> scratch;
  detail::ik_root_rotations(skel, joints.ptr(), T, smooth_forward, r.data(), scratch,
                            "inverse_kinematics");
  DoubleArray out({T, J, 4});
  for (int t = 0; t < T; ++t) {
    const double* p = joints.ptr() + static_cast<int64_t>(t) * J * 3;
    double* q = out.ptr() + static_cast<int64_t>(t) * J * 4;
    q[0] = r[t].w, q[1] = r[t].x, q[2] = r[t].y, q[3] = r[t].z;
    for (const auto& chain : skel.chains) {
      Quat R = r[t];
      for (size_t i = 1; i < chain.size(); ++i) {
        const int a = chain[i - 1], b = chain[i];
        const V3 v = load3(p + 3 * b) - load3(p + 3 * a);
        const double n = detail::norm(v);
        bool ok = n > 0;
        const Eigen::Vector3d& u = skel.raw_offsets[b];
        const Quat g = detail::qbetween(V3{u.x(), u.y(), u.z()}, (1.0 / n) * v, &ok);
        if (!ok)
          throw Error(
              fmt::format("inverse_kinematics: frame {}: bone {} -> {} is degenerate", t, a, b));
        const Quat local = detail::qmul(detail::qinv(R), g);
        q[4 * b] = local.w, q[4 * b + 1] = local.x, q[4 * b + 2] = local.y, q[4 * b + 3] = local.z;
        R = detail::qmul(R, local);
      }
    }
  }
  return out;
}

}  // namespace motion

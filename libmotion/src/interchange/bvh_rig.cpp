#include "motion/interchange/bvh_rig.h"

#include <fmt/format.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cctype>
#include <cmath>

#include "motion/core/error.h"

namespace motion {
namespace {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

const char* axis_name(const Vec3& a) {
  static const char* kNames[3][2] = {{"+X", "-X"}, {"+Y", "-Y"}, {"+Z", "-Z"}};
  int k = 0;
  a.cwiseAbs().maxCoeff(&k);
  return kNames[k][a[k] < 0];
}

// The signed world axis nearest to v.
Vec3 snap_axis(const Vec3& v) {
  int k = 0;
  v.cwiseAbs().maxCoeff(&k);
  Vec3 a = Vec3::Zero();
  a[k] = v[k] < 0 ? -1.0 : 1.0;
  return a;
}

Vec3 flat(const Vec3& v, const Vec3& up) { return v - v.dot(up) * up; }

// The rest pose: every rotation the identity, the root at the origin (its OFFSET and position
// channels are where the body is in the world, not its shape).
struct Rest {
  const Bvh& bvh;
  std::vector<Vec3> pos;
  std::vector<std::vector<int>> kids;
  std::vector<int> count;  // joints in the subtree

  explicit Rest(const Bvh& b)
      : bvh(b), pos(b.joints.size()), kids(b.joints.size()), count(b.joints.size(), 1) {
    for (size_t j = 0; j < b.joints.size(); ++j) {
      const int p = b.joints[j].parent;
      pos[j] = p < 0 ? Vec3::Zero() : Vec3(pos[static_cast<size_t>(p)] + b.joints[j].offset);
      if (p >= 0) kids[static_cast<size_t>(p)].push_back(static_cast<int>(j));
    }
    for (size_t j = b.joints.size(); j-- > 0;)  // parents come before children
      if (b.joints[j].parent >= 0) count[static_cast<size_t>(b.joints[j].parent)] += count[j];
  }
  Vec3 at(const BvhPoint& p) const { return pos[static_cast<size_t>(p.joint)] + p.offset; }
  bool has_end(int j) const { return bvh.joints[static_cast<size_t>(j)].has_end_site; }
  Vec3 end(int j) const {
    return pos[static_cast<size_t>(j)] + bvh.joints[static_cast<size_t>(j)].end_offset;
  }
  const std::string& name(int j) const { return bvh.joints[static_cast<size_t>(j)].name; }
  // Every joint position and End Site of j's subtree.
  void points(int j, std::vector<Vec3>& out) const {
    out.push_back(pos[static_cast<size_t>(j)]);
    if (has_end(j)) out.push_back(end(j));
    for (int c : kids[static_cast<size_t>(j)]) points(c, out);
  }
  double reach(int j, const Vec3& from) const {
    std::vector<Vec3> pts;
    points(j, pts);
    double r = 0;
    for (const auto& p : pts) r = std::max(r, (p - from).norm());
    return r;
  }
  double top(int j, const Vec3& up) const {
    std::vector<Vec3> pts;
    points(j, pts);
    double h = -1e300;
    for (const auto& p : pts) h = std::max(h, p.dot(up));
    return h;
  }
  // From `start`, always into the child whose subtree reaches farthest from `from`.
  std::vector<int> chain(int start, const Vec3& from) const {
    std::vector<int> c{start};
    for (;;) {
      const auto& k = kids[static_cast<size_t>(c.back())];
      if (k.empty()) return c;
      int best = k.front();
      for (int x : k)
        if (reach(x, from) > reach(best, from)) best = x;
      c.push_back(best);
    }
  }
  std::string path(const std::vector<int>& c) const {
    std::vector<std::string> n;
    for (int j : c) n.push_back(name(j));
    return fmt::format("{}", fmt::join(n, " > "));
  }
};

bool has_word(const std::string& name, std::initializer_list<const char*> words) {
  for (const auto& w : bvh_name_words(name))
    for (const char* x : words)
      if (w == x) return true;
  return false;
}

BvhJointSource direct(const Rest& r, int j) {
  BvhJointSource s;
  s.a.joint = j;
  s.how = r.name(j);
  return s;
}

// Our t2m joint indices by name, so that the code reads as anatomy.
struct Ours {
  int pelvis, l_hip, r_hip, spine1, l_knee, r_knee, spine2, l_ankle, r_ankle, spine3, l_foot,
      r_foot, neck, l_collar, r_collar, head, l_shoulder, r_shoulder, l_elbow, r_elbow, l_wrist,
      r_wrist;
  explicit Ours(const Skeleton& skel) {
    auto idx = [&](const char* n) {
      for (int j = 0; j < skel.n_joints; ++j)
        if (skel.joint_names[static_cast<size_t>(j)] == n) return j;
      throw Error(fmt::format(
          "BVH rig: skeleton '{}' has no joint '{}' (finding the body from the hierarchy "
          "needs the t2m joints; give a map file)",
          skel.name, n));
    };
    pelvis = idx("pelvis"), l_hip = idx("left_hip"), r_hip = idx("right_hip"),
    spine1 = idx("spine1");
    l_knee = idx("left_knee"), r_knee = idx("right_knee"), spine2 = idx("spine2");
    l_ankle = idx("left_ankle"), r_ankle = idx("right_ankle"), spine3 = idx("spine3");
    l_foot = idx("left_foot"), r_foot = idx("right_foot"), neck = idx("neck");
    l_collar = idx("left_collar"), r_collar = idx("right_collar"), head = idx("head");
    l_shoulder = idx("left_shoulder"), r_shoulder = idx("right_shoulder");
    l_elbow = idx("left_elbow"), r_elbow = idx("right_elbow"), l_wrist = idx("left_wrist"),
    r_wrist = idx("right_wrist");
  }
};

struct Leg {
  std::vector<int> chain;
  int hip = -1, knee = -1, ankle = -1;
  BvhJointSource toe;
  bool has_toe = false;
  Vec3 toe_rest = Vec3::Zero();
  double length = 0;  // hip -> knee -> ankle
};

struct Arm {
  int attach = 0;  // index into the spine chain
  int start = -1;
  std::vector<int> chain;
  double lateral = 0;
};

}  // namespace

std::vector<std::string> bvh_name_words(const std::string& name) {
  const auto c = name.find_last_of(":|");
  const std::string n = c == std::string::npos ? name : name.substr(c + 1);
  std::vector<std::string> out;
  std::string cur;
  auto flush = [&] {
    if (!cur.empty()) out.push_back(cur);
    cur.clear();
  };
  for (size_t i = 0; i < n.size(); ++i) {
    const unsigned char ch = static_cast<unsigned char>(n[i]);
    if (!std::isalnum(ch)) {
      flush();
      continue;
    }
    if (!cur.empty()) {
      const unsigned char prev = static_cast<unsigned char>(n[i - 1]);
      const bool next_lower =
          i + 1 < n.size() && std::islower(static_cast<unsigned char>(n[i + 1]));
      if ((std::isupper(ch) && std::islower(prev)) ||
          (std::isupper(ch) && std::isupper(prev) && next_lower) ||
          (std::isdigit(ch) != 0) != (std::isdigit(prev) != 0))
        flush();
    }
    cur += static_cast<char>(std::tolower(ch));
  }
  flush();
  return out;
}

char bvh_name_side(const std::string& name) {
  const auto w = bvh_name_words(name);
  char side = 0;
  for (const auto& x : w) {
    const char s = x == "l" || x == "left" ? 'L' : x == "r" || x == "right" ? 'R' : 0;
    if (s && side && s != side) return 0;  // both: no side
    if (s) side = s;
  }
  return side;
}

std::string bvh_name_role(const std::string& name) {
  std::string stem;
  for (const auto& w : bvh_name_words(name))
    if (w != "l" && w != "r" && w != "left" && w != "right" &&
        !std::isdigit(static_cast<unsigned char>(w[0])))
      stem += w;
  auto has = [&](std::initializer_list<const char*> words) {
    for (const char* w : words)
      if (stem.find(w) != std::string::npos) return true;
    return false;
  };
  if (has({"toe", "forefoot"})) return "toe";
  if (has({"foot", "ankle"})) return "ankle";
  if (has({"shin", "knee", "calf", "lowerleg", "lowleg"})) return "knee";
  if (has({"thigh", "upleg", "upperleg"})) return "hip";
  if (has({"pelvis"}) || stem == "hips" || stem == "root" ||
      (stem == "hip" && bvh_name_side(name) == 0))
    return "pelvis";
  if (has({"hip"})) return "hip";
  if (has({"leg"})) return "knee";
  if (has({"collar", "clavicle", "clav"})) return "collar";
  if (has({"forearm", "elbow", "lowerarm", "lowarm"})) return "elbow";
  if (has({"shldr", "shoulder", "upperarm", "uparm", "arm"})) return "shoulder";
  if (has({"hand", "wrist"})) return "wrist";
  if (has({"head"})) return "head";
  if (has({"neck"})) return "neck";
  if (has({"spine", "chest", "abdomen", "back", "torso"})) return "spine";
  return "";
}

namespace {

// Every bone of ours must have a length, or the features are undefined.
void check_bone_lengths(const Bvh& bvh, const Skeleton& skel, const BvhRig& rig, double tiny,
                        const std::string& context) {
  const DoubleArray rest = bvh_rig_rest_positions(bvh, rig);
  auto at = [&](int j) {
    const double* p = rest.ptr() + j * 3;
    return Vec3(p[0], p[1], p[2]);
  };
  for (int j = 1; j < skel.n_joints; ++j) {
    const int p = skel.parents[static_cast<size_t>(j)];
    if ((at(j) - at(p)).norm() < tiny)
      throw Error(fmt::format(
          "{}: our bone {} > {} has no length (from {} and {})", context,
          skel.joint_names[static_cast<size_t>(p)], skel.joint_names[static_cast<size_t>(j)],
          rig.joints[static_cast<size_t>(p)].how, rig.joints[static_cast<size_t>(j)].how));
  }
}

}  // namespace

BvhRig find_bvh_rig(const Bvh& bvh, const Skeleton& skel) {
  const std::string what = bvh.source.empty() ? std::string("BVH") : bvh.source;
  auto fail = [&](const std::string& msg) -> void {
    throw Error(fmt::format("{}: cannot find the body: {}", what, msg));
  };
  const Ours o(skel);
  if (bvh.joints.empty()) fail("the file has no joints");
  const Rest r(bvh);
  BvhRig rig;
  rig.method = "hierarchy";
  rig.joints.resize(static_cast<size_t>(skel.n_joints));

  std::vector<Vec3> all;
  int root = -1;
  for (size_t j = 0; j < bvh.joints.size(); ++j)
    if (bvh.joints[j].parent < 0 && (root < 0 || r.count[j] > r.count[static_cast<size_t>(root)]))
      root = static_cast<int>(j);
  r.points(root, all);
  Vec3 lo = all.front(), hi = all.front();
  for (const auto& p : all) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  const double size = (hi - lo).norm();
  if (!(size > 0))
    fail(fmt::format("every joint of '{}' sits at one point in the rest pose", r.name(root)));

  // 1. The pelvis: the first joint (from the root) where three big branches leave: two legs and
  // the spine. A branch is big when it reaches farther than 15% of the body's size.
  int pelvis = root;
  std::vector<int> big;
  std::string passed;  // a joint on the way down with two big branches: a leg may be missing there
  for (;;) {
    big.clear();
    const Vec3 at = r.pos[static_cast<size_t>(pelvis)];
    for (int c : r.kids[static_cast<size_t>(pelvis)]) {
      if (r.reach(c, at) <= 0.15 * size) continue;
      // A short joint that splits in two big branches (a "Pelvis" under "Hips" holding both
      // legs while the spine leaves "Hips") counts as its branches.
      std::vector<int> split;
      if ((r.pos[static_cast<size_t>(c)] - at).norm() < 0.05 * size)
        for (int g : r.kids[static_cast<size_t>(c)])
          if (r.reach(g, at) > 0.15 * size) split.push_back(g);
      if (split.size() >= 2)
        big.insert(big.end(), split.begin(), split.end());
      else
        big.push_back(c);
    }
    if (big.size() >= 3) break;
    if (big.empty())
      fail(
          fmt::format("no joint has the two legs and the spine leaving it (followed '{}' down to "
                      "'{}', which has "
                      "no big branches){}",
                      r.name(root), r.name(pelvis), passed));
    if (big.size() == 2 && passed.empty())
      passed =
          fmt::format(" ('{}' higher up has only two big branches, {} and {}: is a leg missing?)",
                      r.name(pelvis), r.name(big[0]), r.name(big[1]));
    pelvis = *std::max_element(big.begin(), big.end(), [&](int a, int b) {
      return r.count[static_cast<size_t>(a)] < r.count[static_cast<size_t>(b)];
    });
  }
  const Vec3 P = r.pos[static_cast<size_t>(pelvis)];
  // The legs are the two branches most alike (mirror images: the same joint count and reach,
  // going the same way); the spine is the biggest of the others (it holds the arms and head).
  auto far_point = [&](int c) {
    std::vector<Vec3> pts;
    r.points(c, pts);
    Vec3 f = P;
    for (const auto& p : pts)
      if ((p - P).norm() > (f - P).norm()) f = p;
    return f;
  };
  std::vector<int> legs_start;
  double best_pair = 1e300;
  for (size_t a = 0; a < big.size(); ++a)
    for (size_t b = a + 1; b < big.size(); ++b) {
      const int x = big[a], y = big[b];
      const double score =
          std::abs(r.count[static_cast<size_t>(x)] - r.count[static_cast<size_t>(y)]) +
          10 * std::abs(r.reach(x, P) - r.reach(y, P)) / size +
          ((far_point(x) - P).dot(far_point(y) - P) < 0 ? 100 : 0);
      if (score < best_pair) best_pair = score, legs_start = {x, y};
    }
  int spine_start = -1;
  for (int c : big)
    if (c != legs_start[0] && c != legs_start[1] &&
        (spine_start < 0 ||
         r.count[static_cast<size_t>(c)] > r.count[static_cast<size_t>(spine_start)]))
      spine_start = c;

  // 2. Up: the legs go down. Snapped to the nearest axis (rest poses are authored on axes).
  Leg leg[2];
  Vec3 down = Vec3::Zero();
  for (int i = 0; i < 2; ++i) {
    leg[i].chain = r.chain(legs_start[static_cast<size_t>(i)], P);
    down += (far_point(legs_start[static_cast<size_t>(i)]) - P) / 2;
  }
  const double leg_reach = std::max(r.reach(legs_start[0], P), r.reach(legs_start[1], P));
  const Vec3 f0 = far_point(legs_start[0]) - P, f1 = far_point(legs_start[1]) - P;
  if (down.norm() < 0.5 * leg_reach || f0.dot(f1) < 0.3 * f0.norm() * f1.norm())
    fail(fmt::format("no legs: the two chains below '{}' ({} and {}) do not go the same way{}",
                     r.name(pelvis), r.name(legs_start[0]), r.name(legs_start[1]), passed));
  const Vec3 up = snap_axis(-down);
  rig.rest_up = up;

  // 3. Hip, knee, ankle and toe of each leg, by height above the foot's lowest point.
  for (auto& L : leg) {
    double floor = 1e300;
    for (int j : L.chain) floor = std::min(floor, r.pos[static_cast<size_t>(j)].dot(up));
    if (r.has_end(L.chain.back())) floor = std::min(floor, r.end(L.chain.back()).dot(up));
    const double hp = P.dot(up) - floor;
    auto h = [&](int j) { return (r.pos[static_cast<size_t>(j)].dot(up) - floor) / hp; };
    if (!(hp > 0.2 * size))
      fail(fmt::format("no legs: the chain {} does not go down from the pelvis '{}'",
                       r.path(L.chain), r.name(pelvis)));
    size_t i = 0;
    while (i + 1 < L.chain.size() && h(L.chain[i + 1]) >= 0.7) ++i;
    L.hip = L.chain[i];
    size_t a = i + 1;
    while (a < L.chain.size() && h(L.chain[a]) >= 0.25) ++a;
    if (a >= L.chain.size())
      fail(fmt::format("leg chain {}: no ankle (no joint below a quarter of the hip height)",
                       r.path(L.chain)));
    L.ankle = L.chain[a];
    // Several joints between hip and ankle (twist joints): one named as a knee wins.
    bool named = false;
    for (size_t k = i + 1; k < a; ++k) named |= bvh_name_role(r.name(L.chain[k])) == "knee";
    double best = 1e300;
    for (size_t k = i + 1; k < a; ++k) {
      if (named && bvh_name_role(r.name(L.chain[k])) != "knee") continue;
      const double d = std::abs(h(L.chain[k]) - (h(L.hip) + h(L.ankle)) / 2);
      if (d < best) best = d, L.knee = L.chain[k];
    }
    if (L.knee < 0)
      fail(fmt::format("leg chain {}: no knee between the hip '{}' and the ankle '{}'",
                       r.path(L.chain), r.name(L.hip), r.name(L.ankle)));
    L.length = (r.pos[static_cast<size_t>(L.knee)] - r.pos[static_cast<size_t>(L.hip)]).norm() +
               (r.pos[static_cast<size_t>(L.ankle)] - r.pos[static_cast<size_t>(L.knee)]).norm();
    // The toe: the first joint (or End Site) past the ankle that lies a third of a foot ahead of
    // it (our foot is 17% of the leg). A toe straight below the ankle is no toe.
    const Vec3 pa = r.pos[static_cast<size_t>(L.ankle)];
    for (size_t k = a + 1; k <= L.chain.size() && !L.has_toe; ++k) {
      BvhPoint q;
      if (k < L.chain.size())
        q.joint = L.chain[k];
      else if (r.has_end(L.chain.back()))
        q = {L.chain.back(), bvh.joints[static_cast<size_t>(L.chain.back())].end_offset};
      else
        break;
      if (flat(r.at(q) - pa, up).norm() < 0.06 * L.length) continue;
      L.has_toe = true;
      L.toe.a = q;
      L.toe.how =
          q.offset.isZero() ? r.name(q.joint) : fmt::format("End Site of {}", r.name(q.joint));
      L.toe.synthesized = !q.offset.isZero();
      L.toe_rest = r.at(q);
    }
  }
  Vec3 lat =
      flat(r.pos[static_cast<size_t>(leg[0].hip)] - r.pos[static_cast<size_t>(leg[1].hip)], up);
  if (lat.norm() < 1e-6 * size)
    lat = flat(r.pos[static_cast<size_t>(leg[0].ankle)] - r.pos[static_cast<size_t>(leg[1].ankle)],
               up);
  if (lat.norm() < 1e-6 * size)
    fail(fmt::format("no legs: the chains {} and {} lie on top of each other", r.path(leg[0].chain),
                     r.path(leg[1].chain)));
  lat.normalize();  // towards leg 0

  // 4. Which leg is the left one. With up and the side axis known, forward is one of two
  // directions; left = up x forward.
  int left = -1;  // 0 or 1
  std::string evidence;
  {
    Vec3 toes = Vec3::Zero();
    double foot = 0;
    for (const auto& L : leg)
      if (L.has_toe) {
        toes += flat(L.toe_rest - r.pos[static_cast<size_t>(L.ankle)], up);
        foot += (L.toe_rest - r.pos[static_cast<size_t>(L.ankle)]).norm();
      }
    const double s = lat.cross(up).dot(toes);  // > 0: forward = lat x up, so leg 0 is left
    if (foot > 0 && std::abs(s) > 0.3 * foot) {
      left = s > 0 ? 0 : 1;
      evidence = "the toes point forward in the rest pose";
    }
  }
  const char side0 = bvh_name_side(r.name(leg[0].hip)), side1 = bvh_name_side(r.name(leg[1].hip));
  const int named_left = side0 == 'L' && side1 == 'R' ? 0 : side0 == 'R' && side1 == 'L' ? 1 : -1;
  if (left < 0 && bvh.n_frames() > 0) {
    // The knees bend forward: knee ahead of the hip-ankle line, in the body's own frame. A
    // slight bend (under 5% of the leg) yields to names that say otherwise.
    std::vector<Mat3> g;
    std::vector<Vec3> p;
    double bend = 0;
    for (int64_t t = 0; t < bvh.n_frames(); ++t) {
      bvh_pose(bvh, t, g, p);
      auto at = [&](int j) { return p[static_cast<size_t>(j)]; };
      const Vec3 hips = (at(leg[0].hip) + at(leg[1].hip)) / 2,
                 ankles = (at(leg[0].ankle) + at(leg[1].ankle)) / 2;
      const Vec3 u = (hips - ankles).normalized();
      const Vec3 fwd =
          flat(at(leg[0].hip) - at(leg[1].hip), u).normalized().cross(u);  // if leg 0 is left
      for (const auto& L : leg) bend += (at(L.knee) - (at(L.hip) + at(L.ankle)) / 2).dot(fwd);
    }
    bend /= static_cast<double>(bvh.n_frames()) * 2 * leg[0].length;
    const int by_knees = bend > 0 ? 0 : 1;
    if (std::abs(bend) > 0.05 ||
        (std::abs(bend) > 0.01 && (named_left < 0 || named_left == by_knees))) {
      left = by_knees;
      evidence =
          fmt::format("the knees bend forward in the data (by {:.0f}% of the leg on average)",
                      100 * std::abs(bend));
    }
  }
  if (left < 0 && named_left >= 0) {
    left = named_left;
    evidence = "the names (the geometry says nothing)";
  }
  if (left < 0) {
    const Vec3 fwd = std::abs(up.z()) > 0.5 ? Vec3(-Vec3::UnitY()) : Vec3(Vec3::UnitZ());
    left = up.cross(fwd).dot(lat) > 0 ? 0 : 1;
    evidence = fmt::format(
        "the BVH habit of a rest pose facing {} (neither the geometry nor the names say)",
        axis_name(fwd));
  }
  const Vec3 left_dir = left == 0 ? lat : Vec3(-lat);
  rig.rest_forward = left_dir.cross(up).normalized();
  const Leg& LL = leg[left];
  const Leg& RL = leg[1 - left];
  rig.notes.push_back(fmt::format("rest pose: up {}, forward {}; the left leg is {} ({})",
                                  axis_name(up), axis_name(rig.rest_forward), r.path(LL.chain),
                                  evidence));
  if (named_left >= 0 && named_left != left)
    rig.notes.push_back(fmt::format(
        "warning: the names put the left leg on the other side; trusting the geometry"));

  // 5. The spine: from the pelvis up, into the child that reaches highest. A pair of children
  // that mirror each other (collars, eyes) never continues it.
  auto mirror = [&](const Vec3& v) { return Vec3(v - 2 * v.dot(left_dir) * left_dir); };
  std::vector<int> spine{pelvis, spine_start};
  for (;;) {
    const auto& k = r.kids[static_cast<size_t>(spine.back())];
    int best = -1;
    for (int c : k) {
      const Vec3 oc = bvh.joints[static_cast<size_t>(c)].offset;
      bool paired = false;
      for (int d : k)
        if (d != c && std::abs(oc.dot(left_dir)) > 0.2 * oc.norm() &&
            (oc - mirror(bvh.joints[static_cast<size_t>(d)].offset)).norm() < 0.3 * oc.norm())
          paired = true;
      if (paired) continue;
      if (best < 0 || r.top(c, up) > r.top(best, up)) best = c;
    }
    if (best < 0) break;
    spine.push_back(best);
  }
  // The arms: the two branches off the spine (above the pelvis) that reach farthest sideways.
  Arm arm[2];  // left, right
  for (size_t i = 1; i < spine.size(); ++i) {
    const Vec3 s = r.pos[static_cast<size_t>(spine[i])];
    for (int c : r.kids[static_cast<size_t>(spine[i])]) {
      if (i + 1 < spine.size() && c == spine[i + 1]) continue;
      std::vector<Vec3> pts;
      r.points(c, pts);
      double reach = 0, side = 0;
      for (const auto& p : pts) {
        reach = std::max(reach, std::abs((p - s).dot(left_dir)));
        side += (p - s).dot(left_dir);
      }
      if (reach < 0.15 * LL.length) continue;
      Arm& A = arm[side > 0 ? 0 : 1];
      if (reach > A.lateral) A = {static_cast<int>(i), c, {}, reach};
    }
  }
  for (int s = 0; s < 2; ++s)
    if (arm[s].start < 0)
      fail(fmt::format("no {} arm: no chain leaves the spine ({}) to the {}", s ? "right" : "left",
                       r.path(spine), s ? "right" : "left"));
  const size_t attach = static_cast<size_t>(std::min(arm[0].attach, arm[1].attach));
  const int chest = spine[attach];
  if (arm[0].attach != arm[1].attach)
    rig.notes.push_back(fmt::format(
        "the arms leave the spine at different joints ('{}', '{}'); spine3 is the lower",
        r.name(spine[static_cast<size_t>(arm[0].attach)]),
        r.name(spine[static_cast<size_t>(arm[1].attach)])));
  const double tiny = 0.01 * LL.length;
  auto rp = [&](int j) { return r.pos[static_cast<size_t>(j)]; };

  // 6. Pelvis, spine1-3: spine3 is where the arms leave. With exactly two joints between it and
  // the pelvis they are spine1 and spine2; otherwise those two are interpolated along the chain
  // at our proportions.
  rig.joints[static_cast<size_t>(o.pelvis)] = direct(r, pelvis);
  rig.joints[static_cast<size_t>(o.pelvis)].how += " (where the legs and the spine branch)";
  rig.joints[static_cast<size_t>(o.spine3)] = direct(r, chest);
  rig.joints[static_cast<size_t>(o.spine3)].how += " (where the arms leave the spine)";
  std::vector<int> poly{pelvis};
  for (size_t i = 1; i <= attach; ++i)
    if ((rp(spine[i]) - rp(poly.back())).norm() > tiny) poly.push_back(spine[i]);
  if (poly.back() != chest) poly.back() = chest;  // the chest coincides with a joint below it
  if (poly.size() == 4) {
    rig.joints[static_cast<size_t>(o.spine1)] = direct(r, poly[1]);
    rig.joints[static_cast<size_t>(o.spine2)] = direct(r, poly[2]);
  } else {
    std::vector<double> arc{0};
    for (size_t k = 1; k < poly.size(); ++k)
      arc.push_back(arc.back() + (rp(poly[k]) - rp(poly[k - 1])).norm());
    if (poly.size() < 2 || !(arc.back() > 0))
      fail(fmt::format("no spine: the arms leave at the pelvis '{}'", r.name(pelvis)));
    const double l1 = skel.bone_lengths[static_cast<size_t>(o.spine1)],
                 l2 = skel.bone_lengths[static_cast<size_t>(o.spine2)],
                 l3 = skel.bone_lengths[static_cast<size_t>(o.spine3)];
    const double frac[2] = {l1 / (l1 + l2 + l3), (l1 + l2) / (l1 + l2 + l3)};
    const int ours[2] = {o.spine1, o.spine2};
    for (int q = 0; q < 2; ++q) {
      const double s = frac[q] * arc.back();
      size_t k = 1;
      while (k + 1 < arc.size() && arc[k] < s) ++k;
      BvhJointSource src;
      src.a.joint = poly[k - 1];
      src.b.joint = poly[k];
      src.w = (s - arc[k - 1]) / (arc[k] - arc[k - 1]);
      src.synthesized = true;
      std::vector<int> used(poly.begin(), poly.end());
      src.how = fmt::format("synthesized: {:.0f}% along {} ({:.0f}% of {} > {})", 100 * frac[q],
                            r.path(used), 100 * src.w, r.name(poly[k - 1]), r.name(poly[k]));
      rig.joints[static_cast<size_t>(ours[q])] = src;
    }
  }

  // 7. Neck and head above the chest: the head by name, else the top joint; the neck is the
  // first joint between them, else synthesized at our proportions.
  std::vector<int> upper;
  for (size_t i = attach + 1; i < spine.size(); ++i)
    if ((rp(spine[i]) - rp(upper.empty() ? chest : upper.back())).norm() > tiny)
      upper.push_back(spine[i]);
  if (upper.empty())
    fail(fmt::format("no neck or head: nothing above '{}', where the arms leave the spine ({})",
                     r.name(chest), r.path(spine)));
  int head = -1;
  for (int j : upper)
    if (has_word(r.name(j), {"head"}) && !has_word(r.name(j), {"end", "top", "nub", "site"}))
      head = j;
  if (head < 0) {
    head = upper.back();
    if (upper.size() > 1 && has_word(r.name(head), {"end", "top", "nub", "site"}))
      head = upper[upper.size() - 2];
  }
  rig.joints[static_cast<size_t>(o.head)] = direct(r, head);
  if (upper.front() != head) {
    rig.joints[static_cast<size_t>(o.neck)] = direct(r, upper.front());
  } else {
    BvhJointSource src;
    src.a.joint = chest;
    src.b.joint = head;
    const double ln = skel.bone_lengths[static_cast<size_t>(o.neck)],
                 lh = skel.bone_lengths[static_cast<size_t>(o.head)];
    src.w = ln / (ln + lh);
    src.synthesized = true;
    src.how =
        fmt::format("synthesized: {:.0f}% of {} > {}", 100 * src.w, r.name(chest), r.name(head));
    rig.joints[static_cast<size_t>(o.neck)] = src;
  }

  // 8. Arms: shoulder, elbow, wrist are the three consecutive joints with the longest upper
  // arm + forearm and the least chain left past the wrist (the hand); the collar is the joint
  // before the shoulder, or synthesized halfway from the chest when that joint sits on the
  // chest or the shoulder.
  const int ours_arm[2][4] = {{o.l_collar, o.l_shoulder, o.l_elbow, o.l_wrist},
                              {o.r_collar, o.r_shoulder, o.r_elbow, o.r_wrist}};
  for (int s = 0; s < 2; ++s) {
    Arm& A = arm[s];
    A.chain = r.chain(A.start, rp(chest));
    const auto& c = A.chain;
    std::vector<double> seg(c.size(), 0.0);  // seg[k]: c[k] -> c[k+1]
    for (size_t k = 0; k + 1 < c.size(); ++k) seg[k] = (rp(c[k + 1]) - rp(c[k])).norm();
    if (r.has_end(c.back()))
      seg.back() = bvh.joints[static_cast<size_t>(c.back())].end_offset.norm();
    if (c.size() < 3)
      fail(fmt::format("{} arm chain {}: {} joint(s), need a shoulder, an elbow and a wrist",
                       s ? "right" : "left", r.path(c), c.size()));
    // Names break near ties: each of the three that reads right adds 5% of the arm's length.
    double arm_length = 0;
    for (double x : seg) arm_length += x;
    size_t best = 0;
    double best_score = -1e300;
    for (size_t k = 0; k + 2 < c.size(); ++k) {
      double rem = 0;
      for (size_t m = k + 2; m < c.size(); ++m) rem += seg[m];
      const int named = (bvh_name_role(r.name(c[k])) == "shoulder") +
                        (bvh_name_role(r.name(c[k + 1])) == "elbow") +
                        (bvh_name_role(r.name(c[k + 2])) == "wrist");
      const double score = seg[k] + seg[k + 1] - rem + 0.05 * arm_length * named;
      if (score > best_score) best_score = score, best = k;
    }
    const int sh = c[best], el = c[best + 1], wr = c[best + 2];
    if (seg[best] < tiny || seg[best + 1] < tiny)
      fail(fmt::format("{} arm chain {}: zero-length upper arm or forearm", s ? "right" : "left",
                       r.path(c)));
    rig.joints[static_cast<size_t>(ours_arm[s][1])] = direct(r, sh);
    rig.joints[static_cast<size_t>(ours_arm[s][2])] = direct(r, el);
    rig.joints[static_cast<size_t>(ours_arm[s][3])] = direct(r, wr);
    const double span = (rp(sh) - rp(chest)).norm();
    int collar = -1;
    for (size_t k = 0; k < best; ++k)
      if ((rp(c[k]) - rp(chest)).norm() > 0.2 * span && (rp(sh) - rp(c[k])).norm() > 0.2 * span)
        collar = c[k];
    if (collar >= 0) {
      rig.joints[static_cast<size_t>(ours_arm[s][0])] = direct(r, collar);
    } else {
      BvhJointSource src;
      src.a.joint = chest;
      src.b.joint = sh;
      src.w = 0.5;
      src.synthesized = true;
      src.how = fmt::format(
          "synthesized: halfway {} > {}{}", r.name(chest), r.name(sh),
          best > 0 ? fmt::format(" ('{}' sits on the chest or the shoulder)", r.name(c[best - 1]))
                   : "");
      rig.joints[static_cast<size_t>(ours_arm[s][0])] = src;
    }
  }

  // 9. Legs. A missing toe is synthesized in the ankle's frame along the rest foot direction
  // (forward, 20 degrees down, as a foot from ankle to ball).
  const int ours_leg[2][4] = {{o.l_hip, o.l_knee, o.l_ankle, o.l_foot},
                              {o.r_hip, o.r_knee, o.r_ankle, o.r_foot}};
  for (int s = 0; s < 2; ++s) {
    const Leg& L = s ? RL : LL;
    rig.joints[static_cast<size_t>(ours_leg[s][0])] = direct(r, L.hip);
    rig.joints[static_cast<size_t>(ours_leg[s][1])] = direct(r, L.knee);
    rig.joints[static_cast<size_t>(ours_leg[s][2])] = direct(r, L.ankle);
    if (L.has_toe) {
      rig.joints[static_cast<size_t>(ours_leg[s][3])] = L.toe;
    } else {
      // Until the units are known, the toe is our foot's length relative to the leg (17%);
      // import_bvh then sets it to our foot bone's length in metres (length_m).
      const int foot = ours_leg[s][3];
      const double ratio = skel.bone_lengths[static_cast<size_t>(foot)] /
                           (skel.bone_lengths[static_cast<size_t>(ours_leg[s][1])] +
                            skel.bone_lengths[static_cast<size_t>(ours_leg[s][2])]);
      const double a = 20.0 * M_PI / 180.0;
      BvhJointSource src;
      src.a.joint = L.ankle;
      src.a.offset = (rig.rest_forward * std::cos(a) - up * std::sin(a)) * ratio * L.length;
      src.length_m = skel.bone_lengths[static_cast<size_t>(foot)];
      src.synthesized = true;
      src.how =
          fmt::format("synthesized: toe {:.3f} m ahead of {} and 20 degrees down (our foot bone)",
                      src.length_m, r.name(L.ankle));
      rig.joints[static_cast<size_t>(ours_leg[s][3])] = src;
    }
  }

  // What the names say about the joints found, for --show-map.
  {
    static const char* kRole[] = {"pelvis", "hip",    "hip",    "spine", "knee",     "knee",
                                  "spine",  "ankle",  "ankle",  "spine", "toe",      "toe",
                                  "neck",   "collar", "collar", "head",  "shoulder", "shoulder",
                                  "elbow",  "elbow",  "wrist",  "wrist"};
    int agree = 0, said = 0;
    std::vector<std::string> differ;
    for (int j = 0; j < skel.n_joints && j < 22; ++j) {
      const auto& src = rig.joints[static_cast<size_t>(j)];
      if (src.synthesized || src.a.joint < 0) continue;
      const std::string role = bvh_name_role(r.name(src.a.joint));
      if (role.empty()) continue;
      ++said;
      if (role == kRole[j])
        ++agree;
      else
        differ.push_back(fmt::format("'{}' reads as a {} but is our {}", r.name(src.a.joint), role,
                                     skel.joint_names[static_cast<size_t>(j)]));
    }
    rig.notes.push_back(
        fmt::format("names: {} of the {} joints whose names say a body part agree{}{}", agree, said,
                    differ.empty() ? "" : "; ", fmt::join(differ, "; ")));
  }

  check_bone_lengths(bvh, skel, rig, tiny, what + ": cannot find the body");
  return rig;
}

BvhRig bvh_rig_from_map(const Bvh& bvh, const Skeleton& skel,
                        const std::map<std::string, std::string>& map, const std::string& method) {
  auto bare = [](const std::string& n) {
    const auto c = n.rfind(':');
    return c == std::string::npos ? n : n.substr(c + 1);
  };
  BvhRig rig;
  rig.method = method;
  rig.joints.resize(static_cast<size_t>(skel.n_joints));
  std::vector<std::string> missing;
  for (int j = 0; j < skel.n_joints; ++j) {
    const auto it = map.find(skel.joint_names[static_cast<size_t>(j)]);
    int src = -1;
    if (it != map.end())
      for (size_t b = 0; b < bvh.joints.size() && src < 0; ++b)
        if (bvh.joints[b].name == it->second || bare(bvh.joints[b].name) == it->second)
          src = static_cast<int>(b);
    if (src < 0) {
      missing.push_back(skel.joint_names[static_cast<size_t>(j)] +
                        (it != map.end() ? " (" + it->second + ")" : ""));
      continue;
    }
    rig.joints[static_cast<size_t>(j)].a.joint = src;
    rig.joints[static_cast<size_t>(j)].how = bvh.joints[static_cast<size_t>(src)].name;
  }
  if (!missing.empty())
    throw Error(fmt::format(
        "{}: joint map '{}' leaves {} joint(s) unmatched: {}; give --map FILE with lines "
        "'our_joint = their_joint', or leave the preset out to find the body from the hierarchy",
        bvh.source.empty() ? std::string("BVH") : bvh.source, method, missing.size(),
        fmt::join(missing, ", ")));
  const Rest r(bvh);
  const int head = skel.n_joints > 15 ? 15 : skel.n_joints - 1;
  const Vec3 d = r.pos[static_cast<size_t>(rig.joints[static_cast<size_t>(head)].a.joint)] -
                 r.pos[static_cast<size_t>(rig.joints[0].a.joint)];
  if (d.norm() > 0) rig.rest_up = snap_axis(d);
  return rig;
}

BvhRig bvh_rig_with_map(const Bvh& bvh, const Skeleton& skel,
                        const std::map<std::string, std::string>& map,
                        const std::string& map_name) {
  bool all = true;
  for (const auto& n : skel.joint_names) all = all && map.count(n) > 0;
  if (all) return bvh_rig_from_map(bvh, skel, map, map_name);
  const std::string what = bvh.source.empty() ? std::string("BVH") : bvh.source;
  BvhRig rig;
  try {
    rig = find_bvh_rig(bvh, skel);
  } catch (const Error& e) {
    throw Error(
        fmt::format("{} (the map {} names {} of our {} joints; name them all to skip the "
                    "search)",
                    e.what(), map_name, map.size(), skel.n_joints));
  }
  auto bare = [](const std::string& n) {
    const auto c = n.rfind(':');
    return c == std::string::npos ? n : n.substr(c + 1);
  };
  for (int j = 0; j < skel.n_joints; ++j) {
    const auto it = map.find(skel.joint_names[static_cast<size_t>(j)]);
    if (it == map.end()) continue;
    int src = -1;
    for (size_t b = 0; b < bvh.joints.size() && src < 0; ++b)
      if (bvh.joints[b].name == it->second || bare(bvh.joints[b].name) == it->second)
        src = static_cast<int>(b);
    if (src < 0)
      throw Error(fmt::format("{}: the map {} gives {} = {}, but the file has no joint '{}'", what,
                              map_name, it->first, it->second, it->second));
    BvhJointSource s;
    s.a.joint = src;
    s.how = fmt::format("{} (from the map)", bvh.joints[static_cast<size_t>(src)].name);
    rig.joints[static_cast<size_t>(j)] = s;
  }
  rig.method = "hierarchy and map " + map_name;
  const DoubleArray rest = bvh_rig_rest_positions(bvh, rig);
  Eigen::Vector3d lo = Vec3::Constant(1e300), hi = Vec3::Constant(-1e300);
  for (int j = 0; j < skel.n_joints; ++j) {
    const Vec3 p(rest.data[static_cast<size_t>(j * 3)], rest.data[static_cast<size_t>(j * 3 + 1)],
                 rest.data[static_cast<size_t>(j * 3 + 2)]);
    lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  }
  check_bone_lengths(bvh, skel, rig, 0.005 * (hi - lo).norm(),
                     fmt::format("{} with the map {}", what, map_name));
  return rig;
}

namespace {
Vec3 eval(const BvhPoint& p, const std::vector<Mat3>& g, const std::vector<Vec3>& pos) {
  const size_t j = static_cast<size_t>(p.joint);
  return p.offset.isZero() ? pos[j] : Vec3(pos[j] + g[j] * p.offset);
}
Vec3 eval(const BvhJointSource& s, const std::vector<Mat3>& g, const std::vector<Vec3>& pos) {
  const Vec3 a = eval(s.a, g, pos);
  return s.w == 0 ? a : Vec3((1 - s.w) * a + s.w * eval(s.b, g, pos));
}
}  // namespace

DoubleArray bvh_rig_positions(const Bvh& bvh, const BvhRig& rig) {
  const int64_t nt = bvh.n_frames();
  const int64_t nj = static_cast<int64_t>(rig.joints.size());
  DoubleArray out({nt, nj, 3});
  std::vector<Mat3> g;
  std::vector<Vec3> p;
  for (int64_t t = 0; t < nt; ++t) {
    bvh_pose(bvh, t, g, p);
    for (int64_t j = 0; j < nj; ++j) {
      const Vec3 v = eval(rig.joints[static_cast<size_t>(j)], g, p);
      for (int k = 0; k < 3; ++k) out.data[static_cast<size_t>((t * nj + j) * 3 + k)] = v[k];
    }
  }
  return out;
}

DoubleArray bvh_rig_rest_positions(const Bvh& bvh, const BvhRig& rig) {
  const Rest r(bvh);
  const std::vector<Mat3> g(bvh.joints.size(), Mat3::Identity());
  const int64_t nj = static_cast<int64_t>(rig.joints.size());
  DoubleArray out({nj, 3});
  for (int64_t j = 0; j < nj; ++j) {
    const Vec3 v = eval(rig.joints[static_cast<size_t>(j)], g, r.pos);
    for (int k = 0; k < 3; ++k) out.data[static_cast<size_t>(j * 3 + k)] = v[k];
  }
  return out;
}

}  // namespace motion

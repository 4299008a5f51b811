#include "motion/interchange/bvh_rig.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <fstream>
#include <functional>
#include <random>
#include <sstream>

#include "motion/core/error.h"
#include "motion/core/features.h"
#include "test_data.h"

using namespace motion;
using Vec3 = Eigen::Vector3d;

namespace {

// A small rig as text. Joints come in depth-first order (parents first).
struct Node {
  std::string name;
  int parent;
  Vec3 offset;
  std::string end;  // End Site offset "x y z", or empty
  std::string channels = "3 Zrotation Xrotation Yrotation";
};

std::string bvh_text(const std::vector<Node>& nodes,
                     const std::vector<std::vector<std::string>>& frames,
                     const std::string& eol = "\n", const std::string& frame_time = "0.05") {
  std::string out = "HIERARCHY" + eol;
  std::function<void(int, int)> emit = [&](int j, int depth) {
    const std::string ind(static_cast<size_t>(depth), '\t');
    const Node& n = nodes[static_cast<size_t>(j)];
    out += ind + (n.parent < 0 ? "ROOT " : "JOINT ") + n.name + eol + ind + "{" + eol;
    out += ind + "\tOFFSET " + std::to_string(n.offset.x()) + " " + std::to_string(n.offset.y()) +
           " " + std::to_string(n.offset.z()) + eol;
    if (!n.channels.empty()) out += ind + "\tCHANNELS " + n.channels + eol;
    for (size_t c = 0; c < nodes.size(); ++c)
      if (nodes[c].parent == j) emit(static_cast<int>(c), depth + 1);
    if (!n.end.empty())
      out += ind + "\tEnd Site" + eol + ind + "\t{" + eol + ind + "\t\tOFFSET " + n.end + eol +
             ind + "\t}" + eol;
    out += ind + "}" + eol;
  };
  emit(0, 0);
  out += "MOTION" + eol + "Frames: " + std::to_string(frames.size()) + eol +
         "Frame Time: " + frame_time + eol;
  for (const auto& f : frames) {
    for (size_t i = 0; i < f.size(); ++i) out += (i ? " " : "") + f[i];
    out += eol;
  }
  return out;
}

int channel_count(const std::vector<Node>& nodes) {
  int n = 0;
  for (const auto& x : nodes) n += x.channels.empty() ? 0 : std::stoi(x.channels);
  return n;
}

// `n_frames` frames of zeros, with the root position (when it has one) at `root`.
std::vector<std::vector<std::string>> still_frames(const std::vector<Node>& nodes, int n_frames,
                                                   const std::string& root) {
  std::vector<std::vector<std::string>> frames;
  for (int t = 0; t < n_frames; ++t) {
    std::vector<std::string> f(static_cast<size_t>(channel_count(nodes)), "0");
    if (nodes[0].channels.rfind("6", 0) == 0) {
      std::istringstream in(root);
      for (int k = 0; k < 3; ++k) in >> f[static_cast<size_t>(k)];
    }
    frames.push_back(f);
  }
  return frames;
}

// A Mixamo-like rig in centimetres, Y up, T-pose facing +Z, left at +x, with no toe joints:
// the foot's End Site points straight down, so the toe must be synthesized.
std::vector<Node> mixamo_like(const std::string& ns, bool toes) {
  std::vector<Node> n = {
      {ns + "Hips",
       -1,
       {0, 0, 0},
       "",
       "6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"},
      {ns + "Spine", 0, {0, 10, 0}, ""},
      {ns + "Spine1", 1, {0, 12, 0}, ""},
      {ns + "Spine2", 2, {0, 12, 0}, ""},
      {ns + "Neck", 3, {0, 15, 0}, ""},
      {ns + "Head", 4, {0, 10, 0}, "0 18 0"},
  };
  for (int s : {1, -1}) {
    const std::string side = s > 0 ? "Left" : "Right";
    const int base = static_cast<int>(n.size());
    n.push_back({ns + side + "Shoulder", 3, {5.0 * s, 8, 0}, ""});
    n.push_back({ns + side + "Arm", base, {12.0 * s, 0, 0}, ""});
    n.push_back({ns + side + "ForeArm", base + 1, {27.0 * s, 0, 0}, ""});
    n.push_back(
        {ns + side + "Hand", base + 2, {25.0 * s, 0, 0}, std::to_string(15.0 * s) + " 0 0"});
  }
  for (int s : {1, -1}) {
    const std::string side = s > 0 ? "Left" : "Right";
    const int base = static_cast<int>(n.size());
    n.push_back({ns + side + "UpLeg", 0, {9.0 * s, -5, 0}, ""});
    n.push_back({ns + side + "Leg", base, {0, -42, 0}, ""});
    n.push_back({ns + side + "Foot", base + 1, {0, -42, 0}, toes ? "" : "0 -8 0"});
    if (toes) n.push_back({ns + side + "ToeBase", base + 2, {0, -6, 12}, "0 0 6"});
  }
  return n;
}

Vec3 at(const DoubleArray& j, int64_t t, int joint) {
  const double* p = j.ptr() + (t * j.dim(1) + joint) * 3;
  return Vec3(p[0], p[1], p[2]);
}

bool mapped(const BvhImportReport& rep, const std::string& line) {
  return std::find(rep.mapped.begin(), rep.mapped.end(), line) != rep.mapped.end();
}

}  // namespace

TEST_CASE("BVH name words drop namespaces and split case, digits and separators", "[bvh][rig]") {
  CHECK(bvh_name_words("mixamorig:LeftUpLeg") == std::vector<std::string>{"left", "up", "leg"});
  CHECK(bvh_name_words("lShldr") == std::vector<std::string>{"l", "shldr"});
  CHECK(bvh_name_words("LHipJoint") == std::vector<std::string>{"l", "hip", "joint"});
  CHECK(bvh_name_words("Hip.L") == std::vector<std::string>{"hip", "l"});
  CHECK(bvh_name_words("CS_BVH") == std::vector<std::string>{"cs", "bvh"});
  CHECK(bvh_name_words("Spine3") == std::vector<std::string>{"spine", "3"});
  CHECK(bvh_name_side("lThigh") == 'L');
  CHECK(bvh_name_side("thigh_r") == 'R');
  CHECK(bvh_name_side("RightHand") == 'R');
  CHECK(bvh_name_side("Bip01 L Thigh") == 'L');
  CHECK(bvh_name_side("Spine") == 0);
  CHECK(bvh_name_side("Head") == 0);
}

TEST_CASE("BVH name roles read the common synonyms", "[bvh][rig]") {
  const std::pair<const char*, const char*> cases[] = {{"LeftUpLeg", "hip"},
                                                       {"lThigh", "hip"},
                                                       {"LeftHip", "hip"},
                                                       {"thigh.L", "hip"},
                                                       {"LeftLeg", "knee"},
                                                       {"lShin", "knee"},
                                                       {"RightKnee", "knee"},
                                                       {"calf_r", "knee"},
                                                       {"LeftFoot", "ankle"},
                                                       {"LeftAnkle", "ankle"},
                                                       {"mixamorig:LeftToeBase", "toe"},
                                                       {"LeftForeFoot", "toe"},
                                                       {"lCollar", "collar"},
                                                       {"clavicle_l", "collar"},
                                                       {"lShldr", "shoulder"},
                                                       {"LeftArm", "shoulder"},
                                                       {"LeftShoulder", "shoulder"},
                                                       {"upperarm_l", "shoulder"},
                                                       {"LeftForeArm", "elbow"},
                                                       {"LeftElbow", "elbow"},
                                                       {"lHand", "wrist"},
                                                       {"LeftWrist", "wrist"},
                                                       {"Hips", "pelvis"},
                                                       {"hip", "pelvis"},
                                                       {"Spine2", "spine"},
                                                       {"abdomen", "spine"},
                                                       {"Neck1", "neck"},
                                                       {"Head", "head"},
                                                       {"CS_BVH", ""},
                                                       {"lButtock", ""}};
  for (const auto& [name, role] : cases) {
    INFO(name);
    CHECK(bvh_name_role(name) == role);
  }
}

TEST_CASE("BVH import finds a Mixamo-like rig without toes and synthesizes them", "[bvh][rig]") {
  const auto& skel = Skeleton::t2m();
  const auto nodes = mixamo_like("", false);
  const Bvh bvh = parse_bvh(bvh_text(nodes, still_frames(nodes, 3, "0 97 0")), "'notoes.bvh'");
  BvhImportReport rep;
  const DoubleArray j = import_bvh(bvh, skel, BvhImportOptions{}, &rep);
  CHECK(rep.preset == "hierarchy");
  CHECK(rep.units == "cm");
  CHECK(rep.axis == "y-up");
  CHECK(mapped(rep, "left_hip <- LeftUpLeg"));
  CHECK(mapped(rep, "left_collar <- LeftShoulder"));  // a clavicle, as in Mixamo
  CHECK(mapped(rep, "left_shoulder <- LeftArm"));
  CHECK(mapped(rep, "spine1 <- Spine"));
  CHECK(mapped(rep, "spine3 <- Spine2 (where the arms leave the spine)"));
  REQUIRE(rep.mapped[10].rfind("left_foot <- synthesized: toe", 0) == 0);
  // The toe sits ahead (+Z) of the ankle, about our foot length, and lower; left is +x.
  const Vec3 toe = at(j, 0, 10) - at(j, 0, 7);
  CHECK(toe.z() > 0.1);
  CHECK(toe.norm() == Approx(skel.bone_lengths[10]));
  CHECK(toe.y() < 0);
  CHECK(at(j, 0, 1).x() > 0);
  CHECK(at(j, 0, 16).x() > 0);
  CHECK(at(j, 0, 0).y() == Approx(0.97));
  // With no toes and no motion, only the names tell left from right.
  CHECK_THAT(fmt::format("{}", fmt::join(rep.notes, "\n")), Catch::Contains("the names"));
}

TEST_CASE("BVH import tells left from right by the knees when the rest pose and names cannot",
          "[bvh][rig]") {
  const auto& skel = Skeleton::t2m();
  auto nodes = mixamo_like("", false);  // the feet end straight down: no forward in the rest pose
  for (size_t i = 0; i < nodes.size(); ++i) nodes[i].name = "j" + std::to_string(i);
  // Channel columns: 6 for the root, then 3 (Z, X, Y) per joint in order.
  auto column = [&](size_t joint, int axis) { return 6 + 3 * static_cast<int>(joint - 1) + axis; };
  auto frames = still_frames(nodes, 4, "0 90 0");
  for (auto& f : frames)
    for (size_t thigh : {size_t{14}, size_t{17}}) {
      f[static_cast<size_t>(column(thigh, 1))] = "-30";     // the thigh swings forward
      f[static_cast<size_t>(column(thigh + 1, 1))] = "60";  // and the shin back
    }
  BvhImportReport rep;
  const DoubleArray j =
      import_bvh(parse_bvh(bvh_text(nodes, frames), "'knees.bvh'"), skel, BvhImportOptions{}, &rep);
  CHECK_THAT(fmt::format("{}", fmt::join(rep.notes, "\n")),
             Catch::Contains("the knees bend forward"));
  CHECK(mapped(rep, "left_hip <- j14"));
  CHECK(at(j, 0, 4).z() > at(j, 0, 1).z());  // the knee ahead of the hip, towards +Z
  // Straight legs, no names, no toes: the BVH habit of facing +Z decides, and says so.
  const auto still = still_frames(nodes, 2, "0 97 0");
  BvhImportReport rep2;
  import_bvh(parse_bvh(bvh_text(nodes, still), "'still.bvh'"), skel, BvhImportOptions{}, &rep2);
  CHECK_THAT(fmt::format("{}", fmt::join(rep2.notes, "\n")),
             Catch::Contains("the BVH habit of a rest pose facing +Z"));
  CHECK(mapped(rep2, "left_hip <- j14"));
}

TEST_CASE("BVH import takes the joints a map file names and finds the others", "[bvh][rig]") {
  const auto& skel = Skeleton::t2m();
  // Four spine joints: spine1/spine2 are interpolated unless the map names them.
  auto nodes = mixamo_like("", true);
  nodes.insert(nodes.begin() + 4, Node{"Spine3", 3, {0, 6, 0}, ""});
  for (size_t i = 5; i < nodes.size(); ++i) {
    int& p = nodes[i].parent;
    p = p == 3 ? 4 : p >= 4 ? p + 1 : p;
  }
  const Bvh bvh = parse_bvh(bvh_text(nodes, still_frames(nodes, 2, "0 97 0")), "'spine4.bvh'");
  BvhImportReport rep;
  import_bvh(bvh, skel, BvhImportOptions{}, &rep);
  CHECK(rep.mapped[3].rfind("spine1 <- synthesized", 0) == 0);
  const bipo_test::ScopedTempDir tmp("bvh_map");
  auto write = [&](const std::string& name, const std::string& text) {
    std::ofstream(tmp / name) << text;
    return tmp / name;
  };
  BvhImportOptions opt;
  opt.map_file = write("spine.txt", "# ours = theirs\nspine1 = Spine\nspine2 = Spine2\n");
  const DoubleArray j = import_bvh(bvh, skel, opt, &rep);
  CHECK(rep.preset == "hierarchy and map '" + opt.map_file + "'");
  CHECK(mapped(rep, "spine1 <- Spine (from the map)"));
  CHECK(mapped(rep, "spine2 <- Spine2 (from the map)"));
  CHECK(mapped(rep, "spine3 <- Spine3 (where the arms leave the spine)"));
  CHECK(at(j, 0, 3).y() == Approx(0.97 + 0.10));
  opt.map_file = write("bad.txt", "head = Nope\n");
  CHECK_THROWS_WITH(import_bvh(bvh, skel, opt),
                    Catch::Contains("'spine4.bvh': the map '" + opt.map_file +
                                    "' gives head = Nope, but the file has no joint 'Nope'"));
  opt.map_file = write("zero.txt", "spine2 = Spine3\n");
  CHECK_THROWS_WITH(
      import_bvh(bvh, skel, opt),
      Catch::Contains("our bone spine2 > spine3 has no length (from Spine3 (from the map)"));
}

TEST_CASE("BVH import reads mixamorig: names and the toes from the hierarchy", "[bvh][rig]") {
  const auto& skel = Skeleton::t2m();
  const auto nodes = mixamo_like("mixamorig:", true);
  const Bvh bvh = parse_bvh(bvh_text(nodes, still_frames(nodes, 2, "0 97 0")), "'ns.bvh'");
  BvhImportReport rep;
  const DoubleArray j = import_bvh(bvh, skel, BvhImportOptions{}, &rep);
  CHECK(mapped(rep, "left_foot <- mixamorig:LeftToeBase"));
  CHECK(mapped(rep, "right_wrist <- mixamorig:RightHand"));
  CHECK(mapped(rep, "head <- mixamorig:Head"));
  CHECK_THAT(fmt::format("{}", fmt::join(rep.notes, "\n")),
             Catch::Contains("the toes point forward"));
  // The name presets still work on the same file.
  BvhImportOptions by_name;
  by_name.preset = "mixamo";
  const DoubleArray k = import_bvh(bvh, skel, by_name);
  REQUIRE(k.shape == j.shape);
  for (size_t i = 0; i < k.data.size(); ++i) CHECK(k.data[i] == Approx(j.data[i]).margin(1e-12));
}

TEST_CASE("BVH import takes a rotation-only root from its OFFSET", "[bvh][rig]") {
  const auto& skel = Skeleton::t2m();
  auto nodes = mixamo_like("", true);
  nodes[0].offset = Vec3(0, 97, 0);
  nodes[0].channels = "3 Zrotation Xrotation Yrotation";
  const Bvh bvh = parse_bvh(bvh_text(nodes, still_frames(nodes, 2, "")), "'rot_root.bvh'");
  BvhImportReport rep;
  const DoubleArray j = import_bvh(bvh, skel, BvhImportOptions{}, &rep);
  CHECK(rep.units == "cm");
  CHECK(at(j, 1, 0).y() == Approx(0.97));
  CHECK(at(j, 1, 10).y() == Approx(0.97 - 0.05 - 0.84 - 0.06).margin(1e-9));
}

TEST_CASE("BVH import counts a root height held in both OFFSET and position channels once",
          "[bvh][rig]") {
  const auto& skel = Skeleton::t2m();
  auto nodes = mixamo_like("", true);
  nodes[0].offset = Vec3(0, 97, 0);  // as the 3ds Max export: OFFSET and channels both absolute
  const DoubleArray j =
      import_bvh(parse_bvh(bvh_text(nodes, still_frames(nodes, 2, "0 97 0")), "'both.bvh'"), skel,
                 BvhImportOptions{});
  CHECK(at(j, 0, 0).y() == Approx(0.97));
}

TEST_CASE("BVH position channels on any joint and rotation orders per joint", "[bvh][rig]") {
  const auto& skel = Skeleton::t2m();
  // Position channels on every joint, holding the joint's OFFSET: the same body as without.
  auto nodes = mixamo_like("", true);
  const DoubleArray plain =
      import_bvh(parse_bvh(bvh_text(nodes, still_frames(nodes, 2, "0 97 0")), "'a.bvh'"), skel,
                 BvhImportOptions{});
  std::vector<std::string> frame;
  for (auto& n : nodes) {
    const Vec3 p = n.parent < 0 ? Vec3(0, 97, 0) : n.offset;
    for (int k = 0; k < 3; ++k) frame.push_back(std::to_string(p[k]));
    for (int k = 0; k < 3; ++k) frame.push_back("0");
    n.channels = "6 Xposition Yposition Zposition Yrotation Xrotation Zrotation";
  }
  const DoubleArray six =
      import_bvh(parse_bvh(bvh_text(nodes, {frame, frame}), "'b.bvh'"), skel, BvhImportOptions{});
  REQUIRE(six.shape == plain.shape);
  for (size_t i = 0; i < six.data.size(); ++i)
    CHECK(six.data[i] == Approx(plain.data[i]).margin(1e-9));
  // Channels apply in the order listed: X then Y is Rx * Ry, Y then X is Ry * Rx.
  for (const char* order : {"Xrotation Yrotation", "Yrotation Xrotation"}) {
    const std::vector<Node> two = {{"A", -1, {0, 0, 0}, "", std::string("2 ") + order},
                                   {"B", 0, {1, 0, 0}, "0 1 0", ""}};
    const DoubleArray p = bvh_positions(parse_bvh(bvh_text(two, {{"90", "90"}}), "'order.bvh'"));
    const Vec3 b(p.data[3], p.data[4], p.data[5]);
    const Vec3 want = std::string(order) == "Xrotation Yrotation" ? Vec3(0, 1, 0) : Vec3(0, 0, -1);
    CHECK((b - want).norm() < 1e-12);
  }
}

TEST_CASE("BVH import reads CRLF files with three-digit exponents", "[bvh][rig]") {
  const auto& skel = Skeleton::t2m();
  const auto nodes = mixamo_like("", true);
  auto frames = still_frames(nodes, 2, "0 97 0");
  frames[1][0] = "1.5e-007";
  frames[1][4] = "-2.5E+001";  // Hips Xrotation
  const Bvh bvh = parse_bvh(bvh_text(nodes, frames, "\r\n", ".05"), "'crlf.bvh'");
  CHECK(bvh.frames.data[static_cast<size_t>(bvh.n_channels())] == 1.5e-7);
  CHECK(bvh.frame_time == 0.05);
  CHECK(bvh.joints[5].name == "Head");
  CHECK(bvh.joints[5].end_offset.y() == 18.0);
  const DoubleArray j = import_bvh(bvh, skel, BvhImportOptions{});
  CHECK(j.dim(0) == 2);
  CHECK(at(j, 1, 0).x() == Approx(1.5e-9));
}

TEST_CASE("BVH import finds a rest pose that faces +X by its toes", "[bvh][rig]") {
  const auto& skel = Skeleton::t2m();
  auto nodes = mixamo_like("", true);
  // Turn the rest pose +90 degrees about Y: forward +Z -> +X, left +X -> -Z. The names are
  // swapped too, so that only the geometry can tell the sides.
  auto turn = [](const Vec3& v) { return Vec3(v.z(), v.y(), -v.x()); };
  for (auto& n : nodes) {
    n.offset = turn(n.offset);
    if (!n.end.empty()) {
      std::istringstream in(n.end);
      Vec3 e;
      in >> e.x() >> e.y() >> e.z();
      const Vec3 t = turn(e);
      n.end = fmt::format("{} {} {}", t.x(), t.y(), t.z());
    }
    const auto l = n.name.find("Left"), r = n.name.find("Right");
    if (l != std::string::npos)
      n.name.replace(l, 4, "Right");
    else if (r != std::string::npos)
      n.name.replace(r, 5, "Left");
  }
  BvhImportReport rep;
  const DoubleArray j =
      import_bvh(parse_bvh(bvh_text(nodes, still_frames(nodes, 2, "0 97 0")), "'plus_x.bvh'"), skel,
                 BvhImportOptions{}, &rep);
  const std::string notes = fmt::format("{}", fmt::join(rep.notes, "\n"));
  CHECK_THAT(notes, Catch::Contains("up +Y, forward +X") &&
                        Catch::Contains("the toes point forward") &&
                        Catch::Contains("warning: the names put the left leg on the other side"));
  CHECK(mapped(rep, "left_hip <- RightUpLeg"));  // the joint on the body's left, whatever its name
  CHECK(mapped(rep, "left_wrist <- RightHand"));
  CHECK(at(j, 0, 1).z() < 0);  // left of a body facing +X is -Z
}

TEST_CASE("BVH import finds legs that hang off a short joint of their own", "[bvh][rig]") {
  const auto& skel = Skeleton::t2m();
  // Hips > Pelvis > {LeftUpLeg, RightUpLeg}, Hips > Spine: the legs' branch point is not the
  // spine's.
  auto nodes = mixamo_like("", true);
  nodes.insert(nodes.begin() + 14, Node{"Pelvis", 0, {0, -2, 0}, ""});
  for (size_t i = 15; i < nodes.size(); ++i)
    nodes[i].parent = nodes[i].parent == 0    ? 14
                      : nodes[i].parent >= 14 ? nodes[i].parent + 1
                                              : nodes[i].parent;
  BvhImportReport rep;
  const DoubleArray j =
      import_bvh(parse_bvh(bvh_text(nodes, still_frames(nodes, 2, "0 97 0")), "'pelvis.bvh'"), skel,
                 BvhImportOptions{}, &rep);
  CHECK(mapped(rep, "pelvis <- Hips (where the legs and the spine branch)"));
  CHECK(mapped(rep, "left_hip <- LeftUpLeg"));
  CHECK(mapped(rep, "right_foot <- RightToeBase"));
  CHECK(at(j, 0, 1).y() == Approx(0.97 - 0.07));
}

TEST_CASE("BVH import finds a rig authored Z up", "[bvh][rig]") {
  const auto& skel = Skeleton::t2m();
  auto nodes = mixamo_like("", true);
  // (x, y, z) -> (x, -z, y): the same body with +Z up, facing -Y.
  for (auto& n : nodes) n.offset = Vec3(n.offset.x(), -n.offset.z(), n.offset.y());
  for (auto& n : nodes)
    if (!n.end.empty()) {
      std::istringstream in(n.end);
      double x, y, z;
      in >> x >> y >> z;
      n.end = fmt::format("{} {} {}", x, -z, y);
    }
  const Bvh bvh = parse_bvh(bvh_text(nodes, still_frames(nodes, 2, "10 20 97")), "'zup.bvh'");
  BvhImportReport rep;
  const DoubleArray j = import_bvh(bvh, skel, BvhImportOptions{}, &rep);
  CHECK(rep.axis == "z-up");
  CHECK(at(j, 0, 0).y() == Approx(0.97));
  CHECK(at(j, 0, 15).y() > at(j, 0, 3).y());
  // Back in our frame the body faces +Z with the left side at +x, as the Y-up original.
  CHECK(at(j, 0, 1).x() - at(j, 0, 0).x() == Approx(0.09));
  CHECK(at(j, 0, 10).z() - at(j, 0, 7).z() == Approx(0.12));
}

TEST_CASE("BVH import handles zero-length bones and extra joints (CMU style)", "[bvh][rig]") {
  const auto& skel = Skeleton::t2m();
  // CMU layout: zero-length LHipJoint, LowerBack, Neck and clavicle joints, in CMU units.
  std::vector<Node> n = {
      {"Hips", -1, {0, 0, 0}, "", "6 Xposition Yposition Zposition Zrotation Yrotation Xrotation"},
      {"LowerBack", 0, {0, 0, 0}, ""},
      {"Spine", 1, {0, 2, 0}, ""},
      {"Spine1", 2, {0, 2, 0}, ""},
      {"Neck", 3, {0, 0, 0}, ""},
      {"Neck1", 4, {0, 1.75, 0}, ""},
      {"Head", 5, {0, 1.75, 0}, "0 1.8 0"},
  };
  for (int s : {1, -1}) {
    const int b = static_cast<int>(n.size());
    const std::string side = s > 0 ? "Left" : "Right";
    n.push_back({side + "Shoulder", 3, {0, 0, 0}, ""});
    n.push_back({side + "Arm", b, {3.4 * s, 1.2, 0}, ""});
    n.push_back({side + "ForeArm", b + 1, {5.0 * s, 0, 0}, ""});
    n.push_back({side + "Hand", b + 2, {3.5 * s, 0, 0}, ""});
    n.push_back({side + "FingerBase", b + 3, {0, 0, 0}, std::to_string(0.6 * s) + " 0 0"});
  }
  for (int s : {1, -1}) {
    const int b = static_cast<int>(n.size());
    const std::string side = s > 0 ? "Left" : "Right";
    n.push_back({std::string(s > 0 ? "L" : "R") + "HipJoint", 0, {0, 0, 0}, ""});
    n.push_back({side + "UpLeg", b, {1.4 * s, -1.8, 0.8}, ""});
    n.push_back({side + "Leg", b + 1, {2.4 * s, -6.7, 0}, ""});
    n.push_back({side + "Foot", b + 2, {2.5 * s, -7.0, 0}, ""});
    n.push_back({side + "ToeBase", b + 3, {0.2 * s, -0.4, 2.3}, "0 0 1.2"});
  }
  const Bvh bvh = parse_bvh(bvh_text(n, still_frames(n, 2, "0 16 0")), "'cmu_like.bvh'");
  BvhImportReport rep;
  const DoubleArray j = import_bvh(bvh, skel, BvhImportOptions{}, &rep);
  CHECK(rep.units == "cmu");
  CHECK(rep.scale == Approx(0.0254 / 0.45));
  CHECK(mapped(rep, "left_hip <- LeftUpLeg"));
  CHECK(mapped(rep, "neck <- Neck1"));
  CHECK(mapped(rep, "left_shoulder <- LeftArm"));
  CHECK(rep.mapped[13].rfind("left_collar <- synthesized: halfway Spine1 > LeftArm", 0) == 0);
  CHECK(rep.mapped[3].rfind("spine1 <- synthesized", 0) == 0);
  // Every bone of ours has a length, so the features are defined.
  for (int b = 1; b < 22; ++b)
    CHECK((at(j, 0, b) - at(j, 0, skel.parents[static_cast<size_t>(b)])).norm() > 0.02);
  CHECK_NOTHROW(extract_features(j));
}

TEST_CASE("BVH import says which chain is missing", "[bvh][rig]") {
  const auto& skel = Skeleton::t2m();
  auto nodes = mixamo_like("", true);
  // No arms: drop both arm chains (joints 6..13).
  std::vector<Node> no_arms;
  std::vector<int> remap(nodes.size(), -1);
  for (size_t i = 0; i < nodes.size(); ++i) {
    if (i >= 6 && i <= 13) continue;
    Node x = nodes[i];
    x.parent = x.parent < 0 ? -1 : remap[static_cast<size_t>(x.parent)];
    remap[i] = static_cast<int>(no_arms.size());
    no_arms.push_back(x);
  }
  const Bvh a = parse_bvh(bvh_text(no_arms, still_frames(no_arms, 2, "0 97 0")), "'no_arms.bvh'");
  CHECK_THROWS_WITH(import_bvh(a, skel, BvhImportOptions{}),
                    Catch::Contains("'no_arms.bvh': cannot find the body: no left arm") &&
                        Catch::Contains("Hips > Spine > Spine1 > Spine2 > Neck > Head"));
  // One leg only.
  const std::vector<Node> one_leg(nodes.begin(), nodes.begin() + 18);
  CHECK_THROWS_WITH(
      import_bvh(parse_bvh(bvh_text(one_leg, still_frames(one_leg, 2, "0 97 0")), "'one_leg.bvh'"),
                 skel, BvhImportOptions{}),
      Catch::Contains("'one_leg.bvh': cannot find the body: no legs") &&
          Catch::Contains("'Hips' higher up has only two big branches, Spine and LeftUpLeg: is a "
                          "leg missing?"));
  // A leg without a knee.
  auto stiff = mixamo_like("", true);
  stiff[14].offset = Vec3(9, -47, 0);  // LeftUpLeg ends at the knee's height
  stiff[15].offset = Vec3(0, -42, 0);
  stiff[15].name = "LeftShin";
  stiff[16].offset = Vec3(0, 0, 0.5);  // the "foot" barely moves: LeftShin is the ankle
  CHECK_THROWS_WITH(
      import_bvh(parse_bvh(bvh_text(stiff, still_frames(stiff, 2, "0 97 0")), "'stiff.bvh'"), skel,
                 BvhImportOptions{}),
      Catch::Contains("'stiff.bvh': cannot find the body: leg chain LeftUpLeg > LeftShin") &&
          Catch::Contains("no knee"));
  // One joint only.
  const Bvh one = parse_bvh(
      "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition Yposition Zposition\n End "
      "Site\n {\n  OFFSET 0 1 0\n "
      "}\n}\nMOTION\nFrames: 1\nFrame Time: 0.05\n0 0 0\n",
      "'one.bvh'");
  CHECK_THROWS_WITH(
      import_bvh(one, skel, BvhImportOptions{}),
      Catch::Contains("'one.bvh': cannot find the body: no joint has the two legs and the spine"));
}

namespace {

struct RealFile {
  const char* name;
  const char* units;
  const char* axis;
};

// HumanML3D's facing direction: +Y x (right - left across the hips and shoulders).
Vec3 facing(const DoubleArray& j, int64_t t) {
  const Vec3 across = (at(j, t, 2) - at(j, t, 1)) + (at(j, t, 17) - at(j, t, 16));
  return Vec3::UnitY().cross(across).normalized();
}

}  // namespace

TEST_CASE("BVH import finds the same body in the real files with the names removed",
          "[bvh][rig][golden]") {
  const auto& skel = Skeleton::t2m();
  const std::string dir = bipo_test::data_path("bvh");
  for (const char* name : {"cmu_01_01_cgspeed.bvh", "cmu_03_03_daz_poser_rig.bvh",
                           "cmu_10_01_3dsmax_rig_crlf.bvh", "pybvh_test3_zup_inches_fingers.bvh"}) {
    INFO(name);
    const Bvh bvh = read_bvh(dir + "/" + name);
    Bvh anon = bvh;
    for (size_t i = 0; i < anon.joints.size(); ++i) anon.joints[i].name = "j" + std::to_string(i);
    BvhImportReport rep, rep_anon;
    const DoubleArray a = import_bvh(bvh, skel, BvhImportOptions{}, &rep);
    const DoubleArray b = import_bvh(anon, skel, BvhImportOptions{}, &rep_anon);
    CHECK(rep_anon.units == rep.units);
    CHECK(rep_anon.axis == rep.axis);
    REQUIRE(a.shape == b.shape);
    double worst = 0;
    for (size_t i = 0; i < a.data.size(); ++i)
      worst = std::max(worst, std::abs(a.data[i] - b.data[i]));
    CHECK(worst < 1e-12);
  }
}

TEST_CASE("BVH import reads every real capture file with no flags", "[bvh][rig][golden]") {
  const auto& skel = Skeleton::t2m();
  const std::string dir = bipo_test::data_path("bvh");
  const RealFile files[] = {{"cmu_01_01_cgspeed.bvh", "cmu", "y-up"},
                            {"cmu_03_03_daz_poser_rig.bvh", "cm", "y-up"},
                            {"cmu_10_01_3dsmax_rig_crlf.bvh", "in", "y-up"},
                            {"pybvh_test3_zup_inches_fingers.bvh", "in", "z-up"}};
  for (const auto& f : files) {
    INFO(f.name);
    const Bvh bvh = read_bvh(dir + "/" + f.name);
    BvhImportReport rep;
    const DoubleArray j = import_bvh(bvh, skel, BvhImportOptions{}, &rep);
    INFO(fmt::format("{}", fmt::join(rep.mapped, "\n")) + "\n" +
         fmt::format("{}", fmt::join(rep.notes, "\n")));
    CHECK(rep.units == f.units);
    CHECK(rep.axis == f.axis);
    // Frames: the clip's duration at 20 fps.
    const double duration = static_cast<double>(bvh.n_frames() - 1) * bvh.frame_time;
    const int64_t nt = j.dim(0);
    CHECK(std::abs(static_cast<double>(nt - 1) - duration * 20.0) < 1.0);
    REQUIRE(nt > 10);
    std::vector<double> head, floor, left_ok, ankle_ok;
    int moving = 0, agree = 0;
    for (int64_t t = 0; t < nt; ++t) {
      double low = 1e300;
      for (int b = 0; b < 22; ++b) low = std::min(low, at(j, t, b).y());
      head.push_back(at(j, t, 15).y() - low);
      floor.push_back(
          std::min({at(j, t, 7).y(), at(j, t, 8).y(), at(j, t, 10).y(), at(j, t, 11).y()}));
      // The left foot is on the body's left: left = up x forward.
      const Vec3 left = Vec3::UnitY().cross(facing(j, t));
      left_ok.push_back((at(j, t, 10) - at(j, t, 11)).dot(left) > 0 ? 1.0 : 0.0);
      ankle_ok.push_back((at(j, t, 7) - at(j, t, 8)).dot(left) > 0 ? 1.0 : 0.0);
      if (t > 0) {
        Vec3 v = (at(j, t, 0) - at(j, t - 1, 0)) * 20.0;
        v.y() = 0;
        if (v.norm() > 0.5) {
          ++moving;
          agree += v.dot(facing(j, t)) > 0;
        }
      }
    }
    auto median = [](std::vector<double> v) {
      std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
      return v[v.size() / 2];
    };
    // A human: our head joint is 1.5 m or so above the feet.
    CHECK(median(head) > 1.2);
    CHECK(median(head) < 1.85);
    // The feet are on the floor: the lowest foot joint is near y = 0 most of the time.
    CHECK(std::abs(*std::min_element(floor.begin(), floor.end())) < 0.1);
    CHECK(std::abs(median(floor)) < 0.12);
    double mean_left = 0;
    for (double x : left_ok) mean_left += x / static_cast<double>(left_ok.size());
    double mean_ankle = 0;
    for (double x : ankle_ok) mean_ankle += x / static_cast<double>(ankle_ok.size());
    // 0.8, not 1: in 10_01 the feet cross for 0.9 s (output frames 102-120).
    CHECK(mean_left > 0.8);
    CHECK(mean_ankle > 0.8);
    // Walking: the body faces the way the root moves.
    INFO("moving frames " << moving << ", facing the motion in " << agree);
    if (moving >= 10) CHECK(agree > 0.7 * moving);
    // Features recover to the same joints: joints -> features -> joints gives back every bone's
    // direction (the features keep directions and set our bone lengths), up to the one turn
    // about Y that faces frame 0 to +Z.
    const DoubleArray back = recover_joints(extract_features(j));
    REQUIRE(back.dim(0) == nt - 1);
    auto dir = [&](const DoubleArray& a, int64_t t, int b) {
      return Vec3(at(a, t, b) - at(a, t, skel.parents[static_cast<size_t>(b)])).normalized();
    };
    double sy = 0, sc = 0;
    for (int b = 1; b < 22; ++b) {
      const Vec3 u = dir(j, 0, b), v = dir(back, 0, b);
      sy += u.z() * v.x() - u.x() * v.z();
      sc += u.x() * v.x() + u.z() * v.z();
    }
    const Eigen::Matrix3d turn =
        Eigen::AngleAxisd(std::atan2(sy, sc), Vec3::UnitY()).toRotationMatrix();
    // The features' heading is integrated from per-frame angular velocities, and where the
    // heading passes 180 degrees from frame 0's (01_01 turns around at frame 231) one step of
    // it loses 0.44 degrees, which stays for the frames after. So: under a degree everywhere,
    // and exact in most frames.
    double worst = 0;
    int off = 0;
    for (int64_t t = 0; t < nt - 1; ++t) {
      double e = 0;
      for (int b = 1; b < 22; ++b) e = std::max(e, (turn * dir(j, t, b) - dir(back, t, b)).norm());
      worst = std::max(worst, e);
      off += e > 1e-3;
    }
    CHECK(worst < 0.0175);
    CHECK(off <= nt / 5);
  }
}

TEST_CASE("BVH import of damaged rigs finds a body or says why, never anything else",
          "[bvh][rig]") {
  const auto& skel = Skeleton::t2m();
  std::mt19937 rng(7);
  int found = 0, refused = 0;
  for (int trial = 0; trial < 300; ++trial) {
    auto nodes = mixamo_like(trial % 2 ? "mixamorig:" : "", trial % 3 != 0);
    // Drop a random joint's subtree, zero or stretch some offsets.
    std::uniform_int_distribution<size_t> pick(1, nodes.size() - 1);
    std::vector<bool> gone(nodes.size(), false);
    if (trial % 4 != 0) gone[pick(rng)] = true;
    for (size_t i = 1; i < nodes.size(); ++i)
      gone[i] = gone[i] || gone[static_cast<size_t>(nodes[i].parent)];
    for (int k = 0; k < trial % 5; ++k) {
      const size_t i = pick(rng);
      nodes[i].offset *= std::uniform_real_distribution<double>(0.0, 3.0)(rng);
    }
    std::vector<Node> kept;
    std::vector<int> remap(nodes.size(), -1);
    for (size_t i = 0; i < nodes.size(); ++i) {
      if (gone[i]) continue;
      Node x = nodes[i];
      x.parent = x.parent < 0 ? -1 : remap[static_cast<size_t>(x.parent)];
      remap[i] = static_cast<int>(kept.size());
      kept.push_back(x);
    }
    auto frames = still_frames(kept, 3, "0 97 0");
    std::uniform_real_distribution<double> angle(-90, 90);
    for (auto& f : frames)
      for (size_t c = 3; c < f.size(); ++c) f[c] = std::to_string(angle(rng) * (trial % 7 == 0));
    const Bvh bvh = parse_bvh(bvh_text(kept, frames), "'damaged.bvh'");
    try {
      const DoubleArray j = import_bvh(bvh, skel, BvhImportOptions{});
      for (double v : j.data) REQUIRE(std::isfinite(v));
      ++found;
    } catch (const Error& e) {
      CHECK_THAT(e.what(), Catch::StartsWith("'damaged.bvh': "));
      ++refused;
    }
  }
  CHECK(found > 0);
  CHECK(refused > 0);
}

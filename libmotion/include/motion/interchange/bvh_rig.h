// Finding our 22-joint body in another rig's BVH from its hierarchy and rest pose.
//
// The legs are the two chains that leave the pelvis going down, the spine is the chain going
// up from it to the head, and the arms are the two chains that leave the spine sideways. Left
// and right come from the side each chain is on once the up and forward axes are known (the
// toes in the rest pose, else the knees' bend in the data, else the names, else the BVH habit
// of a rest pose facing +Z). Joint names only break ties (the head among the neck joints, the
// side when the geometry says nothing). Joints the rig lacks are synthesized: a toe along the
// foot, spine1/spine2 along a shorter or longer spine, a collar between the spine and a
// shoulder that sits on the spine, a neck between the chest and the head.
#pragma once

#include <Eigen/Core>
#include <map>
#include <string>
#include <vector>

#include "motion/core/array.h"
#include "motion/core/skeleton.h"
#include "motion/interchange/bvh.h"

namespace motion {

// A point of the source rig: joint `joint`'s global position plus its global rotation applied
// to `offset` (file units, in the rest frame; rotations in a BVH map rest offsets to the world).
struct BvhPoint {
  int joint = -1;
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
};

// How one of our joints is obtained: (1 - w) * a + w * b.
struct BvhJointSource {
  BvhPoint a, b;
  double w = 0;              // 0: a alone
  bool synthesized = false;  // not a joint of the source (an End Site counts as synthesized)
  // > 0: a synthesized point whose a.offset is to be this long in metres once the file's units
  // are known (import_bvh rescales it); until then it has a length in proportion to the rig.
  double length_m = 0;
  std::string how;           // "LeftUpLeg", "synthesized: 40% along Hips > Spine1", ...
};

struct BvhRig {
  std::vector<BvhJointSource> joints;  // [skel.n_joints]
  std::string method;                  // "hierarchy", "preset mixamo", "map file 'x.txt'"
  Eigen::Vector3d rest_up = Eigen::Vector3d::UnitY();       // unit, in the rest pose's frame
  Eigen::Vector3d rest_forward = Eigen::Vector3d::UnitZ();  // unit, perpendicular to rest_up
  std::vector<std::string> notes;  // why: axes, left/right evidence, synthesized joints
};

// Finds the body of the t2m skeleton in `bvh` from the hierarchy and rest pose (see the top of
// this file). Throws motion::Error "<bvh.source>: cannot find the body: ..." naming the chain that
// is missing (legs, spine, arms, neck/head, a knee, ...) and the joints it looked at.
BvhRig find_bvh_rig(const Bvh& bvh, const Skeleton& skel);

// A rig from a name map (our joint -> their joint, names with or without a "ns:" prefix).
// Throws motion::Error listing the unmatched joints.
BvhRig bvh_rig_from_map(const Bvh& bvh, const Skeleton& skel,
                        const std::map<std::string, std::string>& map, const std::string& method);

// A rig with the joints named in `map` taken from those joints (each must exist, else
// motion::Error names the map and the joint) and the others found by find_bvh_rig; when the map
// names all of ours, the hierarchy is not consulted (as bvh_rig_from_map).
BvhRig bvh_rig_with_map(const Bvh& bvh, const Skeleton& skel,
                        const std::map<std::string, std::string>& map, const std::string& map_name);

// Our joints at every frame: [T, J, 3] in file units and file axes.
DoubleArray bvh_rig_positions(const Bvh& bvh, const BvhRig& rig);
// Our joints in the rest pose (every rotation the identity, the root at the origin): [J, 3].
DoubleArray bvh_rig_rest_positions(const Bvh& bvh, const BvhRig& rig);

// Name words as the importer reads them: no namespace ("mixamorig:"), split at case changes,
// digits, '_', '.', '-' and spaces, lower case. "mixamorig:LeftUpLeg" -> {left, up, leg},
// "lShldr" -> {l, shldr}, "Hip.L" -> {hip, l}.
std::vector<std::string> bvh_name_words(const std::string& name);
// 'L', 'R', or 0 when the name says no side (or both).
char bvh_name_side(const std::string& name);
// The body part a joint's name reads as, by common synonyms, or "" when it says none:
// "pelvis", "hip" (Thigh, UpLeg, Hip), "knee" (Shin, Leg, Knee, Calf), "ankle" (Foot, Ankle),
// "toe" (Toe, ToeBase, ForeFoot), "spine" (Spine, Chest, Abdomen), "neck", "head",
// "collar" (Collar, Clavicle), "shoulder" (Shldr, Arm, Shoulder, UpperArm),
// "elbow" (ForeArm, Elbow, LowerArm), "wrist" (Hand, Wrist). Names are ambiguous
// ("LeftShoulder" is a clavicle in CMU and Mixamo rigs), so this only breaks ties.
std::string bvh_name_role(const std::string& name);

}  // namespace motion

// BVH (Biovision Hierarchy) reading and writing, export of our joints with solved rotations,
// and import of other rigs (CMU, Mixamo, custom maps) to our skeleton's joint positions.
#pragma once

#include <Eigen/Core>
#include <map>
#include <string>
#include <vector>

#include "motion/core/array.h"
#include "motion/interchange/pose_solve.h"
#include "motion/core/skeleton.h"

namespace motion {

struct BvhJoint {
  std::string name;
  int parent = -1;                    // index into Bvh::joints, -1 for a root
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  std::vector<std::string> channels;  // "Xposition", "Zrotation", ...
  bool has_end_site = false;
  Eigen::Vector3d end_offset = Eigen::Vector3d::Zero();
  int channel_start = 0;              // first column of this joint in Bvh::frames
};

struct Bvh {
  std::string source;  // names the file in errors ("'a.bvh'"); set by parse_bvh
  std::vector<BvhJoint> joints;
  double frame_time = 0.05;  // seconds
  DoubleArray frames;        // [T, n_channels], rotations in degrees

  int n_channels() const;
  int64_t n_frames() const { return frames.ndim() == 2 ? frames.dim(0) : 0; }
  int find(const std::string& name) const;  // -1 if absent
};

// Parses BVH text; `what` names the source in errors ("'a.bvh': line 12: ...").
Bvh parse_bvh(const std::string& text, const std::string& what);
Bvh read_bvh(const std::string& path);
std::string format_bvh(const Bvh& bvh);
void write_bvh(const std::string& path, const Bvh& bvh);  // atomic

// Global positions of every BVH joint by forward kinematics: [T, n_joints, 3] in file units.
// Channels apply in the order listed, per joint; a position channel replaces that component of
// the joint's OFFSET (so a root whose OFFSET and channels both hold the hip height counts it once).
DoubleArray bvh_positions(const Bvh& bvh);
// One frame of the same: global rotations (rest frame -> world) and positions of every joint.
// Resizes `rot` and `pos` to the joint count.
void bvh_pose(const Bvh& bvh, int64_t t, std::vector<Eigen::Matrix3d>& rot,
              std::vector<Eigen::Vector3d>& pos);

enum class UpAxis { kYUp, kZUp };

struct BvhExportOptions {
  RestPoseKind rest = RestPoseKind::kTPose;
  bool in_place = false;     // remove the root's horizontal motion
  double fps = 0;            // output rate; 0 = the input rate
  double units_scale = 1.0;  // 1 = metres, 100 = centimetres
  UpAxis axis = UpAxis::kYUp;
  void validate() const;
};

// Our joints [T, J, 3] (metres, Y up, at `fps`) -> a BVH with our hierarchy, rotation order ZXY.
// `track` (optional) receives the solved rotations before any axis change.
Bvh make_bvh(const Skeleton& skel, const DoubleArray& joints, double fps, const BvhExportOptions& opt,
             PoseTrack* track = nullptr);

// Linear resampling of positions [T, J, 3] from `fps_in` to `fps_out`.
DoubleArray resample_positions(const DoubleArray& joints, double fps_in, double fps_out);

struct BvhImportOptions {
  // "auto": find the body from the hierarchy and rest pose (motion/interchange/bvh_rig.h);
  // "ours", "mixamo", "cmu": map joints by those names.
  std::string preset = "auto";
  // Lines "our_joint_name = their_joint_name" ('#' comments). Those joints come from the named
  // ones, the others are found from the hierarchy (all named: the hierarchy is not consulted).
  std::string map_file;
  // "auto": from the body's rest height and the root's height in the data; else "m", "cm", "mm",
  // "in" or "cmu" (the CMU ASF length unit, inches / 0.45 = 0.05644 m).
  std::string units = "auto";
  std::string axis = "auto";    // "auto" (the body's up direction in the data), "y-up", "z-up"
  double fps = 20.0;            // output rate
};

struct BvhImportReport {
  std::string preset;       // "hierarchy", a preset, "'map.txt'" or "hierarchy and map 'map.txt'"
  double scale = 1.0;       // file units -> metres
  std::string units;        // "cm", "in", "cmu", ...
  std::string axis;         // "y-up", "z-up", "x-up", "-y-up", ...
  double source_fps = 0;
  std::vector<std::string> mapped;  // "pelvis <- Hips", "left_foot <- synthesized: ...", ...
  std::vector<std::string> notes;   // how the body, the axes and the units were found
};

// A joint-name map for `skel` from a preset name or a map file; throws on unknown names.
std::map<std::string, std::string> bvh_joint_map(const Skeleton& skel, const std::string& preset,
                                                 const std::string& map_file = "");
// Another rig's BVH -> our joint positions [T, J, 3] (metres, Y up) at opt.fps. Throws
// motion::Error naming bvh.source and what is missing or ambiguous.
DoubleArray import_bvh(const Bvh& bvh, const Skeleton& skel, const BvhImportOptions& opt,
                       BvhImportReport* report = nullptr);

}  // namespace motion

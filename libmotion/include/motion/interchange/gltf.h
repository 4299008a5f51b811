// glTF 2.0 binary (GLB) export: a skinned skeleton with one animation, readable by Blender's
// importer and three.js, plus a structural validator used by the tests.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "motion/core/array.h"
#include "motion/interchange/pose_solve.h"
#include "motion/core/skeleton.h"

namespace motion {

struct GlbOptions {
  RestPoseKind rest = RestPoseKind::kTPose;
  bool in_place = false;
  bool with_mesh = true;       // a box per bone, skinned to the bone's joint, so viewers show it
  double bone_width = 0.035;   // metres
  std::string name = "motion";
};

// joints: [T, J, 3] metres, Y up, at `fps`. glTF is Y up, metres, right-handed, +Z forward: the
// same frame as HumanML3D, so no axis change is applied.
std::vector<uint8_t> make_glb(const Skeleton& skel, const DoubleArray& joints, double fps,
                              const GlbOptions& opt = {});
void write_glb(const std::string& path, const std::vector<uint8_t>& glb);  // atomic

struct GlbSummary {
  int n_nodes = 0, n_accessors = 0, n_animations = 0, n_channels = 0, n_skins = 0, n_joints = 0;
  int64_t n_keyframes = 0;
  double duration = 0;
};

// Checks a GLB against the glTF 2.0 rules that matter for this exporter: header and chunk
// layout and padding, JSON structure, buffer views inside the buffer, accessor bounds,
// alignment and types, POSITION and animation-input min/max, increasing key times, node
// hierarchy (a forest, no cycles), skin joints and inverse bind matrix count, index range and
// normalized skin weights. Returns the problems found (empty = valid).
std::vector<std::string> validate_glb(const uint8_t* data, size_t size, GlbSummary* summary = nullptr);

}  // namespace motion

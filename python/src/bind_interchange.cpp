// BVH import/export, GLB export and foot cleanup (motion/interchange), as motion-import,
// motion-export and motion-fix-feet do them.
#include <pybind11/stl.h>

#include "arrays.h"
#include "common.h"
#include "motion/core/bone_lengths.h"
#include "motion/core/features.h"
#include "motion/interchange/bvh.h"
#include "motion/interchange/foot_cleanup.h"
#include "motion/interchange/gltf.h"

namespace bipo_py {
namespace {

using motion::DoubleArray;
using motion::FloatArray;
using motion::Skeleton;

// Joints [T, J, 3] in float64 with their skeleton, from joints or unnormalized features [T, D]
// (recovered; their foot-contact channels give `contacts`).
struct Motion {
  const Skeleton* skel = nullptr;
  DoubleArray joints;
  DoubleArray contacts;  // empty unless the input was features
};

Motion motion_of(const py::handle& obj) {
  FloatArray a = to_array<float>(as_array(obj), "motion");
  Motion mo;
  FloatArray joints;
  if (a.ndim() == 2) {
    const Skeleton& skel = Skeleton::by_feature_dim(static_cast<int>(a.dim(1)));
    motion::check_features(a, skel, "features");
    joints = motion::recover_joints(a, skel);
    mo.contacts = motion::contacts_from_features(a);
  } else if (a.ndim() == 3) {
    joints = std::move(a);
  } else {
    throw motion::Error("motion: expected joints [T, J, 3] or features [T, D], got " +
                        motion::shape_str(a.shape));
  }
  mo.skel = &Skeleton::by_joint_count(static_cast<int>(joints.dim(1)));
  motion::check_joints(joints, *mo.skel, "joints");
  mo.joints = DoubleArray(joints.shape);
  for (size_t i = 0; i < joints.data.size(); ++i) mo.joints.data[i] = joints.data[i];
  return mo;
}

FloatArray to_float(const DoubleArray& d) {
  FloatArray f(d.shape);
  for (size_t i = 0; i < d.data.size(); ++i) f.data[i] = static_cast<float>(d.data[i]);
  return f;
}

motion::RestPoseKind rest_kind(const std::string& rest) {
  if (rest == "tpose") return motion::RestPoseKind::kTPose;
  if (rest == "first-frame") return motion::RestPoseKind::kFirstFrame;
  throw motion::Error("rest: expected 'tpose' or 'first-frame', got '" + rest + "'");
}

void apply_fix_feet(Motion& mo) {
  if (mo.contacts.data.empty()) mo.contacts = motion::contacts_from_joints(*mo.skel, mo.joints);
  mo.joints = motion::fix_feet(*mo.skel, mo.joints, mo.contacts);
}

}  // namespace

void bind_interchange(py::module_& m) {
  m.def(
      "import_bvh",
      [](const py::handle& path, const std::string& preset, const std::string& map_file,
         const std::string& units, const std::string& axis, double fps) {
        const std::string p = path_str(path);
        require_exists(p);
        motion::BvhImportOptions opt;
        opt.preset = preset;
        opt.map_file = map_file;
        opt.units = units;
        opt.axis = axis;
        opt.fps = fps;
        FloatArray j;
        {
          py::gil_scoped_release nogil;
          j = to_float(motion::import_bvh(motion::read_bvh(p), Skeleton::t2m(), opt));
        }
        return to_numpy(std::move(j));
      },
      py::arg("path"), py::arg("preset") = "auto", py::arg("map_file") = "",
      py::arg("units") = "auto", py::arg("axis") = "auto", py::arg("fps") = 20.0,
      R"(Another rig's BVH -> our joints [T, 22, 3] float32, metres, Y up, at `fps`, as motion-import.
preset: auto (find the body from the hierarchy and rest pose), or map by the names of ours, mixamo,
cmu; map_file: lines 'our_joint = their_joint'; units: auto, m, cm, mm, in, cmu; axis: auto,
y-up, z-up.)");
  m.def(
      "export_bvh",
      [](const py::handle& motion_in, const py::handle& path, double fps, const std::string& rest,
         bool in_place, double out_fps, const std::string& units, const std::string& axis,
         bool fix_feet, const std::string& bone_lengths) {
        Motion mo = motion_of(motion_in);
        const auto bones = motion::parse_bone_length_mode(bone_lengths);
        motion::BvhExportOptions opt;
        opt.rest = rest_kind(rest);
        opt.in_place = in_place;
        opt.fps = out_fps;
        if (units != "m" && units != "cm")
          throw motion::Error("units: expected 'm' or 'cm', got '" + units + "'");
        opt.units_scale = units == "cm" ? 100.0 : 1.0;
        if (axis != "y-up" && axis != "z-up")
          throw motion::Error("axis: expected 'y-up' or 'z-up', got '" + axis + "'");
        opt.axis = axis == "z-up" ? motion::UpAxis::kZUp : motion::UpAxis::kYUp;
        opt.validate();
        const std::string p = path_str(path);
        py::gil_scoped_release nogil;
        mo.joints = motion::project_bone_lengths(*mo.skel, mo.joints, bones);
        if (fix_feet) apply_fix_feet(mo);
        motion::write_bvh(p, motion::make_bvh(*mo.skel, mo.joints, fps, opt));
      },
      py::arg("motion"), py::arg("path"), py::arg("fps") = 20.0, py::arg("rest") = "tpose",
      py::arg("in_place") = false, py::arg("out_fps") = 0.0, py::arg("units") = "m",
      py::arg("axis") = "y-up", py::arg("fix_feet") = false, py::arg("bone_lengths") = "clip",
      R"(Writes joints [T, J, 3] or unnormalized features [T, 263] (at `fps`) as a BVH with our hierarchy
and solved rotations, as motion-export. rest: tpose or first-frame; out_fps 0 = fps; units m or
cm; axis y-up or z-up; fix_feet pins the feet during contact first; bone_lengths: clip (each
bone at its median length over the clip, the default), skeleton or off, as --bone-lengths.)");
  m.def(
      "export_glb",
      [](const py::handle& motion_in, const py::handle& path, double fps, const std::string& rest,
         bool in_place, bool with_mesh, const std::string& name, bool fix_feet,
         const std::string& bone_lengths) {
        Motion mo = motion_of(motion_in);
        const auto bones = motion::parse_bone_length_mode(bone_lengths);
        motion::GlbOptions opt;
        opt.rest = rest_kind(rest);
        opt.in_place = in_place;
        opt.with_mesh = with_mesh;
        opt.name = name.empty() ? "motion" : name;
        const std::string p = path_str(path);
        py::gil_scoped_release nogil;
        mo.joints = motion::project_bone_lengths(*mo.skel, mo.joints, bones);
        if (fix_feet) apply_fix_feet(mo);
        motion::write_glb(p, motion::make_glb(*mo.skel, mo.joints, fps, opt));
      },
      py::arg("motion"), py::arg("path"), py::arg("fps") = 20.0, py::arg("rest") = "tpose",
      py::arg("in_place") = false, py::arg("with_mesh") = true, py::arg("name") = "motion",
      py::arg("fix_feet") = false, py::arg("bone_lengths") = "clip",
      R"(Writes joints [T, J, 3] or unnormalized features [T, 263] (at `fps`) as a skinned glTF binary
(.glb) with one animation, as motion-export; bone_lengths as export_bvh.)");
  m.def(
      "fix_feet",
      [](const py::handle& motion_in, int blend, double threshold, bool recompute_contacts) {
        Motion mo = motion_of(motion_in);
        motion::FootCleanupOptions opt;
        opt.blend_frames = blend;
        opt.threshold = threshold;
        opt.validate();
        FloatArray out;
        {
          py::gil_scoped_release nogil;
          if (recompute_contacts || mo.contacts.data.empty())
            mo.contacts = motion::contacts_from_joints(*mo.skel, mo.joints, opt.threshold);
          out = to_float(motion::fix_feet(*mo.skel, mo.joints, mo.contacts, opt));
        }
        return to_numpy(std::move(out));
      },
      py::arg("motion"), py::arg("blend") = 4, py::arg("threshold") = 0.002,
      py::arg("recompute_contacts") = false,
      R"(Foot-contact cleanup, as motion-fix-feet: joints [T, J, 3] or features [T, 263] -> joints
[T, J, 3] float32 with the feet pinned during contact (two-bone IK, blended over `blend` frames).
Contacts come from the features' contact channels, else (or with recompute_contacts) from the
joints at `threshold` m^2 per frame.)");
}

}  // namespace bipo_py

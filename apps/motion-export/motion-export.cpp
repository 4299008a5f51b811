// motion-export: joints or features -> BVH, glTF binary (GLB), AMASS or SMPL parameter .npz.
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <optional>

#include "common/app.h"
#include "common/args.h"
#include "common/bone_flags.h"
#include "common/record_io.h"
#include "motion/core/features.h"
#include "motion/core/record.h"
#include "motion/data/amass.h"
#include "motion/interchange/bvh.h"
#include "motion/interchange/foot_cleanup.h"
#include "motion/interchange/gltf.h"
#include "motion/interchange/smpl_export.h"
#include "motion/io/file.h"

using namespace motion;

namespace {

std::string output_path(const std::string& out, const std::string& name, size_t index, size_t count) {
  if (count <= 1) return out;
  // Several records: OUT.bvh -> OUT_<name>.bvh (or OUT_<index>).
  const std::string ext = file_extension(out);
  const std::string stem = out.substr(0, out.size() - ext.size());
  return fmt::format("{}_{}{}", stem, name.empty() ? std::to_string(index) : name, ext);
}

std::string format_of(const std::string& out) {
  const std::string ext = file_extension(out);
  if (ext == ".bvh" || ext == ".glb") return ext.substr(1);
  if (ext == ".npz") return "amass";
  throw Error(fmt::format("'{}': unknown output format '{}' (expected .bvh, .glb or .npz, or --format)", out, ext));
}

}  // namespace

int main(int argc, char** argv) {
  return app::run("motion-export", [&]() -> int {
    auto cli_ptr = app::make_cli(
        "motion-export",
        "Exports joints or features as BVH, glTF binary (GLB), AMASS .npz (SMPL-H poses [T, 156], trans, betas, gender, mocap_framerate) or SMPL parameters (pose [T, 72], trans), with joint rotations solved from the positions (swing from bone directions, twist from the limb planes, continuous elsewhere). AMASS and SMPL files are Z up, in AMASS's axes: our Y-up (x, y, z) is written as (-x, z, y), which motion-humanml3d reads back to (x, y, z); the hands are at rest. Bones are first set to their median length over the clip, directions kept (--bone-lengths).",
        "motion-synth --family walk --seed 1 | motion-features | motion-export --fix-feet --axis z-up --units cm -o walk.bvh");
    CLI::App& cli = *cli_ptr;
    std::string input = "-", rest = "tpose", units = "m", axis = "y-up", format, body_model, bones = "clip";
    app::CommonOptions common;
    common.output = "";
    double fps = 0;
    bool in_place = false, fix = false;
    SmplExportOptions smpl;
    app::add_input(cli, input);
    cli.add_option("-o,--output", common.output, "Output file: .bvh, .glb or .npz (several records: OUT_<name>.ext)")
        ->required();
    cli.add_option("--format", format, "bvh, glb, amass or smpl-params (default: by extension, .npz = amass)")
        ->check(CLI::IsMember({"bvh", "glb", "amass", "smpl-params"}));
    cli.add_option("--rest-pose", rest, "BVH/GLB rest pose: tpose or first-frame")->check(CLI::IsMember({"tpose", "first-frame"}));
    cli.add_flag("--in-place", in_place, "Remove the root's horizontal motion");
    cli.add_option("--fps", fps, "BVH output frame rate (default: the input's)")->check(app::positive());
    cli.add_option("--units", units, "BVH units: m or cm")->check(CLI::IsMember({"m", "cm"}));
    cli.add_option("--axis", axis, "BVH up axis: y-up or z-up")->check(CLI::IsMember({"y-up", "z-up"}));
    cli.add_option("--body-model", body_model, "AMASS/SMPL: SMPL-H model.npz whose J_regressor · v_template gives the rest joints (default: our skeleton's T-pose)")
        ->check(CLI::ExistingFile);
    cli.add_option("--betas", smpl.betas, "AMASS/SMPL: shape coefficients (at most 16), written and applied to --body-model")
        ->expected(1, 16);
    cli.add_option("--gender", smpl.gender, "AMASS/SMPL: male, female or neutral")
        ->check(CLI::IsMember({"male", "female", "neutral"}));
    cli.add_flag("--fix-feet", fix, "Pin the feet during ground contact first (two-bone IK, blended; after --bone-lengths)");
    app::add_bone_lengths(cli, bones);
    app::add_split(cli, common);
    app::add_log_level(cli);
    app::parse(cli, argc, argv);
    if (format.empty()) format = format_of(common.output);
    std::optional<BodyModel> bm;
    if (!body_model.empty()) bm = BodyModel::load_npz(body_model);
    smpl.body_model = bm ? &*bm : nullptr;
    smpl.in_place = in_place;
    smpl.validate();
    std::vector<Record> records;
    auto src = app::open_input(input, common.split, RecordKind::kJoints);
    app::for_each_record(*src, [&](Record& r) { records.push_back(std::move(r)); });
    if (records.empty()) throw Error(fmt::format("'{}': no records", input));
    for (size_t i = 0; i < records.size(); ++i) {
      Record& r = records[i];
      const std::string what = fmt::format("record {} ('{}')", i, r.name);
      DoubleArray j = require_record_joints(r, what);
      DoubleArray contacts;
      if (r.kind == RecordKind::kFeatures) contacts = contacts_from_features(r.floats());
      const Skeleton& skel = Skeleton::by_joint_count(static_cast<int>(j.dim(1)));
      j = project_bone_lengths(skel, j, parse_bone_length_mode(bones));
      if (fix) {
        if (contacts.data.empty()) contacts = contacts_from_joints(skel, j);
        const double before = foot_skating_cm_s(skel, j, contacts, r.fps);
        j = fix_feet(skel, j, contacts);
        app::info("{}: foot skating {:.2f} -> {:.2f} cm/s", what, before, foot_skating_cm_s(skel, j, contacts, r.fps));
      }
      const std::string out = output_path(common.output, r.name, i, records.size());
      const RestPoseKind rk = rest == "tpose" ? RestPoseKind::kTPose : RestPoseKind::kFirstFrame;
      if (format == "bvh") {
        BvhExportOptions opt;
        opt.rest = rk;
        opt.in_place = in_place;
        opt.fps = fps;
        opt.units_scale = units == "cm" ? 100.0 : 1.0;
        opt.axis = axis == "z-up" ? UpAxis::kZUp : UpAxis::kYUp;
        PoseTrack track;
        write_bvh(out, make_bvh(skel, j, r.fps, opt, &track));
        app::info("wrote '{}' ({} frames, largest frame-to-frame joint rotation {:.1f} deg)", out,
                  track.root_pos.dim(0), max_rotation_jump_deg(track));
      } else if (format == "glb") {
        GlbOptions opt;
        opt.rest = rk;
        opt.in_place = in_place;
        opt.name = r.name.empty() ? "motion" : r.name;
        write_glb(out, make_glb(skel, j, r.fps, opt));
        app::info("wrote '{}' ({} frames)", out, j.dim(0));
      } else {
        PoseTrack track;
        const SmplMotion m = solve_smpl(skel, j, r.fps, smpl, &track);
        if (format == "amass") write_amass_npz(out, m);
        else write_smpl_params_npz(out, m);
        app::info("wrote '{}' ({}, {} frames at {} fps, Z up, largest frame-to-frame joint rotation {:.1f} deg)", out,
                  format, j.dim(0), r.fps, max_rotation_jump_deg(track));
      }
    }
    return 0;
  });
}

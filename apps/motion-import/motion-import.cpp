// motion-import: another rig's BVH (CMU, Mixamo, Daz, 3ds Max, custom) -> our 22-joint positions at
// 20 fps.
#include <fmt/format.h>

#include <CLI/CLI.hpp>

#include "common/app.h"
#include "common/args.h"
#include "common/record_io.h"
#include "motion/core/features.h"
#include "motion/interchange/bvh.h"
#include "motion/io/file.h"

using namespace motion;

int main(int argc, char** argv) {
  return app::run("motion-import", [&]() -> int {
    auto cli_ptr = app::make_cli(
        "motion-import",
        "Imports a BVH of another skeleton as our 22-joint positions (metres, Y up, 20 fps), or as "
        "263-dim features with --features. The body is found from the hierarchy and the rest pose "
        "(legs, spine, arms; names only break ties), and joints the rig lacks (toes, spine joints, "
        "collars) are synthesized; --show-map says what was found and why. Units and the up axis "
        "come from the body's size and direction in the data. --preset or --map maps joints by "
        "name instead; --units and --axis override the detection.",
        "motion-synth --family walk --seed 1 | motion-features | motion-export -o walk.bvh && "
        "motion-import walk.bvh --show-map --features -o back.npy");
    CLI::App& cli = *cli_ptr;
    std::string input;
    app::CommonOptions common;
    BvhImportOptions opt;
    bool features = false, show_map = false;
    cli.add_option("input", input, "BVH file")->required();
    app::add_output(cli, common);
    cli.add_option(
           "--preset", opt.preset,
           "auto (find the body from the hierarchy), or map by the names of: ours, mixamo, cmu")
        ->check(CLI::IsMember({"auto", "ours", "mixamo", "cmu"}));
    cli.add_option("--map", opt.map_file,
                   "Joint map file: lines 'our_joint = their_joint' ('#' comments); joints it "
                   "leaves out are found from the hierarchy");
    cli.add_option("--units", opt.units,
                   "File units: auto, m, cm, mm, in, cmu (the CMU ASF unit, 0.0564 m)")
        ->check(CLI::IsMember({"auto", "m", "cm", "mm", "in", "cmu"}));
    cli.add_option("--axis", opt.axis, "File up axis: auto, y-up, z-up")
        ->check(CLI::IsMember({"auto", "y-up", "z-up"}));
    cli.add_option("--fps", opt.fps, "Output frame rate")->check(app::positive());
    cli.add_flag("--features", features, "Write 263-dim features instead of joints");
    cli.add_flag("--show-map", show_map,
                 "Print on stderr which source joint became each of ours, and why");
    app::add_log_level(cli);
    app::parse(cli, argc, argv);
    const Skeleton& skel = Skeleton::t2m();
    BvhImportReport rep;
    const DoubleArray j = import_bvh(read_bvh(input), skel, opt, &rep);
    app::info("'{}': preset {}, {} units -> m x{}, {}, {:.2f} fps -> {} frames at {} fps", input,
              rep.preset, rep.units, rep.scale, rep.axis, rep.source_fps, j.dim(0), opt.fps);
    if (show_map) {
      fmt::print(stderr, "'{}': body found by {}\n", input, rep.preset);
      for (const auto& m : rep.mapped) fmt::print(stderr, "  {}\n", m);
      for (const auto& n : rep.notes) fmt::print(stderr, "  {}\n", n);
    }
    FloatArray jf(j.shape);
    for (size_t i = 0; i < j.data.size(); ++i) jf.data[i] = static_cast<float>(j.data[i]);
    std::string name = input.substr(input.find_last_of('/') + 1);
    name = name.substr(0, name.size() - file_extension(name).size());
    Record r = features ? Record::features(name, extract_features(jf)) : Record::joints(name, jf);
    r.fps = opt.fps;
    r.meta["source"] = input;
    r.meta["import_preset"] = rep.preset;
    auto sink = app::open_output(common.output);
    sink->write(r);
    sink->close();
    return 0;
  });
}

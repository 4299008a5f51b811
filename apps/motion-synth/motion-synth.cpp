// motion-synth: the synthetic text-motion dataset, or one synthetic clip.
//
//   motion-synth -o data/synthetic [--clips 3000 | --small] [--seed 0] [--mirror]
//   motion-synth --family walk --seconds 4 --seed 1 -o walk.npy     (joints [T, 22, 3])
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <algorithm>
#include <cstdio>
#include <thread>

#include "common/app.h"
#include "common/args.h"
#include "common/record_io.h"
#include "motion/data/dataset.h"
#include "motion/core/error.h"
#include "motion/io/file.h"
#include "motion/io/npy.h"
#include "motion/core/record.h"
#include "motion/data/synthetic.h"

namespace {

using namespace motion;

FloatArray to_float(const DoubleArray& a) {
  FloatArray f(a.shape);
  for (size_t i = 0; i < a.data.size(); ++i) f.data[i] = static_cast<float>(a.data[i]);
  return f;
}

int run_clip(const std::string& family, double seconds, uint64_t seed, bool mirror,
             const std::string& out, const std::string& text_out) {
  synth::ClipSpec spec = synth::sample_clip(synth::parse_family(family), seed, seconds);
  if (mirror) spec = synth::mirror_spec(spec);
  const FloatArray joints = to_float(synth::generate_joints(spec));  // [T, 22, 3]
  const std::vector<Caption> caps = synth::make_captions(spec);
  Record r = Record::joints(fmt::format("{}_{}", synth::family_name(spec.family), seed), joints);
  r.fps = synth::kFps;
  for (const auto& c : caps) r.captions.push_back(c.text);
  r.meta["family"] = synth::family_name(spec.family);
  r.meta["seed"] = seed;
  r.meta["generator"] = "motion-synth";
  auto sink = app::open_output(out);
  sink->write(r);
  sink->close();
  if (!text_out.empty()) {
    std::string s;
    for (const auto& c : caps) s += format_caption_line(c) + "\n";
    write_file_atomic(text_out, s.data(), s.size());
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  return app::run("motion-synth", [&]() -> int {
    auto cli = app::make_cli("motion-synth",
                             "Builds the synthetic text-motion dataset (HumanML3D layout), or writes one synthetic "
                             "clip's joints [T, 22, 3] with --family.",
                             "motion-synth -o data/synthetic --mirror\n"
                             "  motion-synth --family walk --seconds 4 --seed 1 | motion-features | motion-render -o walk.mp4");
    std::string out = "-", family, text_out;
    int n_clips = 3000;
    app::CommonOptions common;
    double seconds = 0;
    bool small = false, mirror = false, list = false, quiet = false, no_pack = false;
    cli->add_option("-o,--output", out,
                   "Dataset folder; with --family a .npy file, a record stream file or - (stdout stream)");
    cli->add_option("--family", family, "Write one clip of this family (see --list-families)");
    cli->add_option("--seconds", seconds, "Clip length in seconds (2..10; default: drawn)")
        ->check(CLI::Range(0.0, 10.0));
    cli->add_option("--text", text_out, "With --family: also write its captions (HumanML3D texts format)");
    app::add_seed(*cli, common);
    cli->add_option("--clips", n_clips, "Number of original clips")->check(CLI::Range(1, 1000000));
    cli->add_flag("--small", small, "A 48-clip dataset for tests (seconds to build)");
    cli->add_flag("--mirror", mirror,
                 "Dataset: add HumanML3D-style M<id> mirrored copies; --family: mirror the clip");
    app::add_threads(*cli, common);
    cli->add_flag("--no-pack", no_pack, "Dataset: skip the HDF5 pack synthetic.h5");
    cli->add_flag("--list-families", list, "Print the family names and exit");
    cli->add_flag("-q,--quiet", quiet, "No progress on stderr");
    app::add_log_level(*cli);
    app::parse(*cli, argc, argv);
    quiet = quiet || app::log_level() < app::LogLevel::kInfo;
    if (list) {
      for (auto f : synth::all_families()) fmt::print("{}\n", synth::family_name(f));
      return 0;
    }
    const uint64_t seed = common.seed;
    if (!family.empty()) return run_clip(family, seconds, seed, mirror, out, text_out);
    if (is_std_stream(out)) throw Error("a dataset needs an output folder: -o DIR");

    synth::SynthOptions opt = small ? synth::SynthOptions::small() : synth::SynthOptions{};
    opt.out_dir = out;
    if (!small || cli->count("--clips")) opt.n_clips = n_clips;
    opt.seed = seed;
    opt.mirror = mirror;
    opt.threads = common.threads > 0 ? common.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    opt.write_h5 = !no_pack;
    auto progress = [&](int64_t done, int64_t total) {
      if (!quiet && (done % 100 == 0 || done == total))
        fmt::print(stderr, "\rmotion-synth: {}/{} clips", done, total);
    };
    const synth::SynthReport rep = synth::build_dataset(opt, progress);
    if (!quiet)
      fmt::print(stderr, "\nmotion-synth: {} clips, {} frames in {:.1f} s -> {}\n", rep.n_clips,
                 rep.n_rows, rep.seconds, out);
    return 0;
  });
}

// motion-humanml3d: builds HumanML3D from AMASS, SMPL-H and HumanML3D's index.csv / texts.zip.
//
//   motion-humanml3d --amass amass_data --smplh body_models/smplh --index index.csv
//       --humanact12 pose_data/humanact12 --texts texts.zip --splits HumanML3D -o HumanML3D
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "common/app.h"
#include "motion/data/humanml3d_build.h"

int main(int argc, char** argv) {
  return app::run("motion-humanml3d", [&]() -> int {
    CLI::App cli{"Builds the HumanML3D dataset (HumanML3D layout) from AMASS .npz files, the SMPL-H "
                 "body model and HumanML3D's index.csv, texts.zip and split files."};
    motion::HumanML3DBuildOptions opt;
    bool quiet = false;
    cli.add_option("--amass", opt.amass_dir, "AMASS root (<dataset>/<subject>/<seq>_poses.npz)")->required();
    cli.add_option("--smplh", opt.smplh_dir, "SMPL-H folder with male/model.npz and female/model.npz")->required();
    cli.add_option("--index", opt.index_csv, "HumanML3D's index.csv")->required();
    cli.add_option("--humanact12", opt.humanact12_dir, "HumanML3D's pose_data/humanact12, unzipped");
    cli.add_option("--texts", opt.texts, "HumanML3D's texts.zip (or a folder of <id>.txt)");
    cli.add_option("--splits", opt.splits_dir, "Folder with train/val/test/train_val/all.txt");
    cli.add_option("--pose-cache", opt.pose_cache, "Where posed AMASS sequences are kept (default: OUT/pose_data)");
    cli.add_option("-o,--output", opt.out_dir, "Output dataset folder")->required();
    cli.add_option("--threads", opt.threads, "Worker threads")->check(CLI::Range(1, 256));
    cli.add_flag("-q,--quiet", quiet, "No progress on stderr");
    try {
      cli.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
      return cli.exit(e);
    }
    auto progress = [&](int64_t done, int64_t total) {
      if (!quiet && (done % 50 == 0 || done == total))
        fmt::print(stderr, "\rmotion-humanml3d: {}/{} sources", done, total);
    };
    const motion::HumanML3DBuildReport rep = motion::build_humanml3d(opt, progress);
    if (!quiet) fmt::print(stderr, "\n");
    for (const auto& s : rep.missing_sources) fmt::print(stderr, "motion-humanml3d: warning: missing source {}\n", s);
    for (const auto& f : rep.failed) fmt::print(stderr, "motion-humanml3d: warning: skipped {}\n", f);
    fmt::print(stderr, "motion-humanml3d: {} of {} rows -> {} clips (with M copies) in {:.1f} s; {} missing sources, {} skipped\n",
               rep.n_rows - static_cast<int64_t>(rep.failed.size()), rep.n_rows, rep.n_clips, rep.seconds,
               rep.missing_sources.size(), rep.failed.size());
    return 0;
  });
}

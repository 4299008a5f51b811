// motion-pack: a dataset folder -> one HDF5 pack (motion/h5pack.h) that training reads fast.
#include "common/app.h"
#include "common/args.h"
#include "motion/data/dataset.h"
#include "motion/core/error.h"
#include "motion/data/h5pack.h"
#include "motion/io/file.h"

int main(int argc, char** argv) {
  return app::run("motion-pack", [&] {
    auto cli = app::make_cli(
        "motion-pack",
        "Packs the features, lengths, captions, names and split labels of a HumanML3D-layout "
        "dataset folder (and its Mean/Std) into one HDF5 file; --check reads a pack back and "
        "prints a summary.",
        "motion-pack HumanML3D/ -o humanml3d.h5 && motion-pack --check humanml3d.h5");
    app::CommonOptions o;
    std::string in, check;
    app::add_input(*cli, in)->description("Dataset folder");
    app::add_output(*cli, o)->description("Output .h5 pack");
    app::add_split(*cli, o);
    app::add_log_level(*cli);
    cli->add_option("--check", check, "Read this pack and print a summary instead")->type_name("FILE");
    app::parse(*cli, argc, argv);

    if (!check.empty()) {
      const auto p = motion::read_pack(check);
      int64_t n_caps = 0;
      for (const auto& c : p.captions) n_caps += static_cast<int64_t>(c.size());
      fmt::print("{}: {} clips, {} frames, {} dims at {:g} fps, {} captions, stats: {}\n", check,
                 p.n_clips(), p.features.dim(0), p.feature_dim(), p.fps, n_caps,
                 p.mean.numel() ? "yes" : "no");
      for (const char* s : {"train", "val", "test"})
        fmt::print("  {}: {} clips\n", s, p.split_indices(s).size());
      return 0;
    }
    if (motion::is_std_stream(in)) throw motion::Error("expected a dataset folder as input");
    if (motion::is_std_stream(o.output)) throw motion::Error("an HDF5 pack needs an output file: -o FILE.h5");
    const motion::Dataset ds(in);
    motion::write_pack(ds, o.output, o.split);
    app::info("{} -> {}", ds.root(), o.output);
    return 0;
  });
}

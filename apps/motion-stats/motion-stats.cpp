// motion-stats: HumanML3D Mean/Std over a dataset folder or a stream of features.
#include <optional>

#include "common/app.h"
#include "common/args.h"
#include "motion/data/normalize.h"
#include "common/record_io.h"

int main(int argc, char** argv) {
  return app::run("motion-stats", [&] {
    auto cli = app::make_cli(
        "motion-stats",
        "Computes the feature statistics Mean.npy and Std.npy over every clip of a dataset folder "
        "or a stream of unnormalized features, as HumanML3D's cal_mean_variance (float64 sums, "
        "std averaged within each feature group).",
        "motion-stats HumanML3D/ --split train --mean Mean.npy --std Std.npy");
    app::CommonOptions o;
    std::string in, mean_path, std_path;
    std::optional<double> feat_bias;
    app::add_input(*cli, in);
    app::add_split(*cli, o);
    app::add_log_level(*cli);
    cli->add_option("--mean", mean_path, "Output Mean.npy [D]")->type_name("FILE")->required();
    cli->add_option("--std", std_path, "Output Std.npy [D]")->type_name("FILE")->required();
    cli->add_option("--feat-bias", feat_bias,
                    "Divide the std of the root and foot-contact dims by B (T2M training loaders use 5)")
        ->type_name("B")
        ->check(app::positive());
    app::parse(*cli, argc, argv);

    auto src = app::open_input(in, o.split);
    std::optional<motion::StatsAccumulator> acc;
    int64_t n_clips = 0;
    app::for_each_record(*src, [&](motion::Record& r) {
      app::require_kind(r, motion::RecordKind::kFeatures);
      if (r.meta.value("normalized", false))
        throw motion::Error("features are normalized: statistics need unnormalized features");
      const auto feats = r.floats();  // [N, D]
      if (feats.ndim() != 2)
        throw motion::Error(fmt::format("expected features [N, D], got {}", motion::shape_str(feats.shape)));
      app::require_finite(feats, "features");
      if (!acc) acc.emplace(static_cast<int>(feats.dim(1)));
      acc->add(feats);
      ++n_clips;
    });
    if (!acc || acc->n_rows() == 0) throw motion::Error(fmt::format("{}: no feature frames to average", src->what()));
    auto stats = acc->finish();
    if (feat_bias) stats = stats.with_feat_bias(*feat_bias);
    stats.save(mean_path, std_path);
    app::info("{} clips, {} frames, {} dims -> {}, {}", n_clips, acc->n_rows(), stats.dim(), mean_path, std_path);
    return 0;
  });
}

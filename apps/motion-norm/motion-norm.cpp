// motion-norm: normalize or denormalize a stream of features with Mean/Std.
#include <optional>

#include "common/app.h"
#include "common/args.h"
#include "motion/data/dataset.h"
#include "motion/data/normalize.h"
#include "common/record_io.h"

int main(int argc, char** argv) {
  return app::run("motion-norm", [&] {
    auto cli = app::make_cli(
        "motion-norm",
        "Normalizes features, (x - mean) / std, or denormalizes them, x * std + mean. The "
        "statistics come from --mean/--std or from a dataset folder's Mean.npy/Std.npy (--stats). "
        "Records carry meta.normalized, so a stream is never normalized twice.",
        "motion-norm new_joint_vecs/012314.npy --stats HumanML3D/ -o 012314_norm.bipo");
    app::CommonOptions o;
    std::string in, mean_path, std_path, stats_dir;
    bool denorm = false;
    std::optional<double> feat_bias;
    app::add_input(*cli, in);
    app::add_output(*cli, o);
    app::add_split(*cli, o);
    app::add_log_level(*cli);
    auto* mean_opt = cli->add_option("--mean", mean_path, "Mean.npy [D]")->type_name("FILE");
    auto* std_opt = cli->add_option("--std", std_path, "Std.npy [D]")->type_name("FILE");
    auto* stats_opt = cli->add_option("--stats", stats_dir, "Dataset folder holding Mean.npy and Std.npy")
                          ->type_name("DIR");
    mean_opt->needs(std_opt)->excludes(stats_opt);
    std_opt->needs(mean_opt)->excludes(stats_opt);
    cli->add_flag("-d,--denormalize", denorm, "Denormalize instead of normalizing");
    cli->add_option("--feat-bias", feat_bias, "Divide the std of the root and foot-contact dims by B")
        ->type_name("B")
        ->check(app::positive());
    app::parse(*cli, argc, argv);
    if (mean_path.empty() && stats_dir.empty())
      throw CLI::RequiredError("--mean and --std, or --stats");
    if (!stats_dir.empty()) {
      const motion::Dataset ds(stats_dir);
      mean_path = ds.mean_path();
      std_path = ds.std_path();
    }
    auto norm = motion::Normalizer::load(mean_path, std_path);
    if (feat_bias) norm = norm.with_feat_bias(*feat_bias);

    auto src = app::open_input(in, o.split);
    auto sink = app::open_output(o.output);
    app::for_each_record(*src, [&](motion::Record& r) {
      app::require_kind(r, motion::RecordKind::kFeatures);
      // A .npy carries no meta: only a record that says otherwise is refused.
      const auto it = r.meta.find("normalized");
      const bool known = it != r.meta.end() && it->is_boolean();
      if (!denorm && known && it->get<bool>()) throw motion::Error("features are already normalized");
      if (denorm && known && !it->get<bool>())
        throw motion::Error("features are not normalized (meta.normalized is false)");
      const auto feats = r.floats();  // [N, D]
      app::require_finite(feats, "features");
      r.payload = motion::make_npy(denorm ? norm.denormalize(feats) : norm.normalize(feats));
      r.meta["normalized"] = !denorm;
      sink->write(r);
    });
    sink->close();
    return 0;
  });
}

// motion-features: joint positions [T, 22, 3] -> HumanML3D features [T-1, 263].
#include "common/app.h"
#include "common/args.h"
#include "motion/core/features.h"
#include "common/record_io.h"

int main(int argc, char** argv) {
  return app::run("motion-features", [&] {
    auto cli = app::make_cli(
        "motion-features",
        "Turns joint positions (T, 22, 3) at 20 fps into HumanML3D's 263-dim features (T-1, 263), "
        "as HumanML3D's process_file. Reads .npy files, record streams or a dataset folder "
        "(its new_joints/).",
        "motion-features new_joints/012314.npy -o 012314.npy");
    app::CommonOptions o;
    std::string in;
    motion::FeatureOptions fo;
    bool no_uniform = false;
    app::add_input(*cli, in);
    app::add_output(*cli, o);
    app::add_split(*cli, o);
    app::add_log_level(*cli);
    std::string shard;
    app::add_shard(*cli, shard);
    cli->add_flag("--no-uniform-skeleton", no_uniform,
                  "Skip retargeting to the target bone lengths (inputs that already have them)");
    cli->add_option("--feet-threshold", fo.feet_threshold,
                    "Foot contact threshold: squared displacement per frame in m^2; negative = "
                    "the skeleton's own (0.002 for t2m, 0.05 for KIT)")
        ->type_name("M2");
    app::parse(*cli, argc, argv);
    fo.uniform_skeleton = !no_uniform;
    fo.validate();

    app::ShardedInput src(in, o.split, app::resolve_shard(shard), motion::RecordKind::kJoints);
    auto sink = app::open_output(o.output);
    app::for_each_record(src, [&](motion::Record& r) {
      app::require_kind(r, motion::RecordKind::kJoints);
      const auto joints = r.floats();  // [T, 22, 3]
      app::require_finite(joints, "joints");
      motion::FeatureOptions opt = fo;
      opt.skeleton = &app::skeleton_of_joints(joints);  // t2m (22 joints) or kit (21)
      motion::check_joints(joints, *opt.skeleton, "joints");
      motion::Record out = motion::Record::features(r.name, motion::extract_features(joints, opt));
      out.fps = r.fps;
      out.captions = r.captions;
      out.meta = r.meta;
      sink->write(out);
    });
    sink->close();
    return 0;
  });
}

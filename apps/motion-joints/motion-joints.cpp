// motion-joints: HumanML3D features [N, 263] -> joint positions [N, 22, 3] (recover_from_ric).
#include "common/app.h"
#include "common/args.h"
#include "common/bone_flags.h"
#include "motion/core/features.h"
#include "common/record_io.h"

int main(int argc, char** argv) {
  return app::run("motion-joints", [&] {
    auto cli = app::make_cli(
        "motion-joints",
        "Recovers joint positions (N, 22, 3) from unnormalized 263-dim features (N, 263), as "
        "HumanML3D's recover_from_ric. The positions are kept as decoded unless --bone-lengths "
        "projects them onto constant bone lengths (motion-render and motion-export do by default).",
        "motion-joints new_joint_vecs/012314.npy -o 012314_joints.npy\n"
        "  motion-generate --text \"a person jogs\" | motion-joints --bone-lengths clip -o jog.npy");
    app::CommonOptions o;
    std::string in, bones = "off";
    app::add_input(*cli, in);
    app::add_output(*cli, o);
    app::add_bone_lengths(*cli, bones);
    app::add_split(*cli, o);
    app::add_log_level(*cli);
    app::parse(*cli, argc, argv);

    auto src = app::open_input(in, o.split);
    auto sink = app::open_output(o.output);
    app::for_each_record(*src, [&](motion::Record& r) {
      app::require_kind(r, motion::RecordKind::kFeatures);
      if (r.meta.value("normalized", false))
        throw motion::Error("features are normalized: denormalize them first (motion-norm --denormalize)");
      const auto feats = r.floats();  // [N, D]
      app::require_finite(feats, "features");
      const auto& skel = app::skeleton_of_features(feats);
      motion::check_features(feats, skel, "features");
      motion::Record out = motion::Record::joints(r.name, app::apply_bone_lengths(bones, motion::recover_joints(feats, skel)));
      out.fps = r.fps;
      out.captions = r.captions;
      out.meta = r.meta;
      sink->write(out);
    });
    sink->close();
    return 0;
  });
}

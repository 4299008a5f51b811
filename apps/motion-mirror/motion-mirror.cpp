// motion-mirror: left/right mirror of joints or features (told apart by shape) and captions.
#include "common/app.h"
#include "common/args.h"
#include "motion/core/features.h"
#include "motion/core/mirror.h"
#include "common/record_io.h"

int main(int argc, char** argv) {
  return app::run("motion-mirror", [&] {
    auto cli = app::make_cli(
        "motion-mirror",
        "Mirrors motions left/right: joints (T, J, 3) by negating x and swapping sides, 263-dim "
        "features by the exact involution of the spec, captions by swapping direction words. "
        "Names get HumanML3D's M prefix (M000021), or lose it.",
        "motion-mirror new_joint_vecs/012314.npy -o M012314.npy");
    app::CommonOptions o;
    std::string in;
    bool keep_name = false;
    app::add_input(*cli, in);
    app::add_output(*cli, o);
    app::add_split(*cli, o);
    app::add_log_level(*cli);
    cli->add_flag("--keep-name", keep_name, "Keep record names (no M prefix toggling)");
    app::parse(*cli, argc, argv);

    auto src = app::open_input(in, o.split);
    auto sink = app::open_output(o.output);
    app::for_each_record(*src, [&](motion::Record& r) {
      if (r.kind != motion::RecordKind::kJoints && r.kind != motion::RecordKind::kFeatures)
        throw motion::Error(fmt::format("expected joints or features, got {}", motion::record_kind_name(r.kind)));
      const auto a = r.floats();
      if (r.kind == motion::RecordKind::kJoints) {
        app::require_finite(a, "joints");
        const auto& skel = app::skeleton_of_joints(a);
        motion::check_joints(a, skel, "joints");
        r.payload = motion::make_npy(motion::mirror_joints(a, skel));
      } else {
        if (r.meta.value("normalized", false))
          throw motion::Error("features are normalized: denormalize them first (motion-norm --denormalize)");
        app::require_finite(a, "features");
        const auto& skel = app::skeleton_of_features(a);
        motion::check_features(a, skel, "features");
        r.payload = motion::make_npy(motion::mirror_features(a, skel));
      }
      for (auto& c : r.captions) c = motion::mirror_caption(c);
      if (!keep_name && !r.name.empty())
        r.name = r.name[0] == 'M' ? r.name.substr(1) : "M" + r.name;
      r.meta["mirrored"] = !r.meta.value("mirrored", false);
      sink->write(r);
    });
    sink->close();
    return 0;
  });
}

// motion-fix-feet: a filter that pins the feet during ground contact (joints in, joints out).
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "common/app.h"
#include "common/args.h"
#include "common/record_io.h"
#include "motion/core/features.h"
#include "motion/interchange/foot_cleanup.h"

using namespace motion;

int main(int argc, char** argv) {
  return app::run("motion-fix-feet", [&]() -> int {
    auto cli_ptr = app::make_cli(
        "motion-fix-feet",
        "Pins the feet while they are in ground contact: two-bone IK on each leg, blended in and out. Contacts come from the features' four foot channels, or are recomputed from the joints. Writes joints and reports foot skating (mean horizontal foot speed during contact) before and after.",
        "motion-fix-feet new_joint_vecs/012314.npy --log-level info -o fixed.npy && motion-render fixed.npy -o fixed.mp4");
    CLI::App& cli = *cli_ptr;
    std::string input = "-";
    app::CommonOptions common;
    FootCleanupOptions opt;
    bool recompute = false;
    app::add_input(cli, input);
    app::add_output(cli, common);
    app::add_split(cli, common);
    cli.add_option("--blend", opt.blend_frames, "Frames to fade the correction in and out")->check(CLI::Range(0, 100));
    cli.add_option("--threshold", opt.threshold, "Contact threshold on the squared displacement per frame (m^2)")
        ->check(app::positive());
    cli.add_flag("--recompute-contacts", recompute, "Recompute contacts from the joints even for feature input");
    app::add_log_level(cli);
    app::parse(cli, argc, argv);
    auto src = app::open_input(input, common.split, RecordKind::kJoints);
    auto sink = app::open_output(common.output);
    app::for_each_record(*src, [&](Record& r) {
      FloatArray joints;
      DoubleArray contacts;
      if (r.kind == RecordKind::kFeatures) {
        const FloatArray f = r.floats();
        const Skeleton& skel = Skeleton::by_feature_dim(static_cast<int>(f.dim(1)));
        check_features(f, skel, "features");
        joints = recover_joints(f, skel);
        if (!recompute) contacts = contacts_from_features(f);
      } else if (r.kind == RecordKind::kJoints) {
        joints = r.floats();
      } else {
        throw Error(fmt::format("expected joints or features, got {}", record_kind_name(r.kind)));
      }
      const Skeleton& skel = Skeleton::by_joint_count(static_cast<int>(joints.ndim() == 3 ? joints.dim(1) : 0));
      check_joints(joints, skel, "joints");
      DoubleArray j(joints.shape);
      for (size_t i = 0; i < j.data.size(); ++i) j.data[i] = joints.data[i];
      if (contacts.data.empty()) contacts = contacts_from_joints(skel, j, opt.threshold);
      const DoubleArray fixed = fix_feet(skel, j, contacts, opt);
      app::info("'{}': foot skating {:.2f} -> {:.2f} cm/s", r.name, foot_skating_cm_s(skel, j, contacts, r.fps),
                foot_skating_cm_s(skel, fixed, contacts, r.fps));
      FloatArray out(fixed.shape);
      for (size_t i = 0; i < out.data.size(); ++i) out.data[i] = static_cast<float>(fixed.data[i]);
      Record o = Record::joints(r.name, out);
      o.fps = r.fps;
      o.captions = r.captions;
      o.meta = r.meta;
      o.meta["foot_cleanup"] = true;
      sink->write(o);
    });
    sink->close();
    return 0;
  });
}

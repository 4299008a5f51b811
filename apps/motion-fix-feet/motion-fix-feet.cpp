// motion-fix-feet: a filter that pins the feet during ground contact (joints in, joints out).
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "common/app.h"
#include "common/args.h"
#include "common/record_io.h"
#include "motion/core/features.h"
#include "motion/core/record.h"
#include "motion/interchange/foot_cleanup.h"

using namespace motion;

namespace {
int64_t changed(const DoubleArray& a, const DoubleArray& b) {
  int64_t n = 0;
  for (size_t i = 0; i < a.data.size(); ++i) n += (a.data[i] > 0.5) != (b.data[i] > 0.5);
  return n;
}
}  // namespace

int main(int argc, char** argv) {
  return app::run("motion-fix-feet", [&]() -> int {
    auto cli_ptr = app::make_cli(
        "motion-fix-feet",
        "Pins the feet while they are in ground contact: two-bone IK on each leg, blended in and out. Contacts come from the features' four foot channels, or are recomputed from the joints. Writes joints and reports foot skating (mean horizontal foot speed during contact, cm/s) before and after, on stderr and in each record's meta[\"foot_skating\"].",
        "motion-fix-feet new_joint_vecs/012314.npy --log-level info -o fixed.npy && motion-render fixed.npy -o fixed.mp4");
    CLI::App& cli = *cli_ptr;
    std::string input = "-";
    app::CommonOptions common;
    FootCleanupOptions opt;
    bool recompute = false;
    double height = 0.0;
    app::add_input(cli, input);
    app::add_output(cli, common);
    app::add_split(cli, common);
    cli.add_option("--blend", opt.blend_frames, "Frames to fade the correction in and out")->check(CLI::Range(0, 100));
    cli.add_option("--threshold", opt.threshold, "Contact threshold on the squared displacement per frame (m^2)")
        ->check(app::positive());
    cli.add_flag("--recompute-contacts", recompute,
                 "Feature input: take the contacts from the joints instead of the four foot channels, by "
                 "HumanML3D's rule (a foot joint is in contact while its squared displacement to the next "
                 "frame is below --threshold: 0.002 m^2 = 0.89 m/s at 20 fps). Use it for generated "
                 "features, whose contact channels often disagree with the feet. Joint input always does this");
    cli.add_option("--contact-height", height,
                   "Recompute contacts (implies --recompute-contacts) and also require the foot joint to be "
                   "less than H metres above its lowest point in the clip (0 = no height test, as HumanML3D)")
        ->type_name("H")
        ->check(CLI::Range(0.0, 10.0));
    app::add_log_level(cli);
    app::parse(cli, argc, argv);
    if (height > 0) recompute = true;
    auto src = app::open_input(input, common.split, RecordKind::kJoints);
    auto sink = app::open_output(common.output);
    app::for_each_record(*src, [&](Record& r) {
      const DoubleArray j = require_record_joints(r, "input");
      DoubleArray contacts;
      if (r.kind == RecordKind::kFeatures) contacts = contacts_from_features(r.floats());
      const Skeleton& skel = Skeleton::by_joint_count(static_cast<int>(j.dim(1)));
      nlohmann::json report = {{"contacts", contacts.data.empty() || recompute ? "joints" : "features"}};
      if (contacts.data.empty() || recompute) {
        const DoubleArray given = contacts;
        contacts = contacts_from_joints(skel, j, opt.threshold, height);
        if (!given.data.empty()) {
          report["features_contacts_cm_s"] = foot_skating_cm_s(skel, j, given, r.fps);
          report["relabelled"] = changed(given, contacts);
          app::info("'{}': contacts recomputed from the joints; foot skating {:.2f} cm/s with the features' own "
                    "contacts, {} of {} foot-frames relabelled", r.name, report["features_contacts_cm_s"].get<double>(),
                    changed(given, contacts), contacts.numel());
        }
      }
      const DoubleArray fixed = fix_feet(skel, j, contacts, opt);
      report["before_cm_s"] = foot_skating_cm_s(skel, j, contacts, r.fps);
      report["after_cm_s"] = foot_skating_cm_s(skel, fixed, contacts, r.fps);
      app::info("'{}': foot skating {:.2f} -> {:.2f} cm/s", r.name, report["before_cm_s"].get<double>(),
                report["after_cm_s"].get<double>());
      FloatArray out(fixed.shape);
      for (size_t i = 0; i < out.data.size(); ++i) out.data[i] = static_cast<float>(fixed.data[i]);
      Record o = Record::joints(r.name, out);
      o.fps = r.fps;
      o.captions = r.captions;
      o.meta = r.meta;
      o.meta["foot_cleanup"] = true;
      o.meta["foot_skating"] = report;  // cm/s: before and after, with the contacts used
      sink->write(o);
    });
    sink->close();
    return 0;
  });
}

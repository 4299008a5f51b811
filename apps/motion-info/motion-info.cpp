// motion-info: a summary of the records of any input, as text or JSON lines.
#include <cmath>
#include <limits>

#include "common/app.h"
#include "common/args.h"
#include "motion/core/bone_lengths.h"
#include "motion/core/features.h"
#include "motion/core/record.h"
#include "motion/interchange/foot_cleanup.h"
#include "motion/io/file.h"
#include "common/record_io.h"

namespace {

nlohmann::json summarize(const motion::Record& r, int64_t index) {
  nlohmann::json j = {{"index", index},
                      {"name", r.name},
                      {"kind", motion::record_kind_name(r.kind)},
                      {"dtype", motion::dtype_name(r.payload.dtype)},
                      {"shape", r.payload.shape},
                      {"fps", r.fps},
                      {"captions", r.captions},
                      {"meta", r.meta}};
  const bool frames = r.kind != motion::RecordKind::kTokens && !r.payload.shape.empty();
  if (frames) {
    j["n_frames"] = r.payload.shape[0];
    j["seconds"] = r.payload.shape[0] / r.fps;
  }
  const auto v = r.payload.to<double>();
  double lo = std::numeric_limits<double>::infinity(), hi = -lo, sum = 0;
  int64_t n_finite = 0, n_bad = 0;
  for (double x : v.data) {
    if (!std::isfinite(x)) { ++n_bad; continue; }
    lo = std::min(lo, x);
    hi = std::max(hi, x);
    sum += x;
    ++n_finite;
  }
  j["n_nonfinite"] = n_bad;
  if (n_finite) {
    j["min"] = lo;
    j["max"] = hi;
    j["mean"] = sum / n_finite;
  }
  return j;
}

const motion::Skeleton& skeleton_of(const motion::DoubleArray& joints) {
  return motion::Skeleton::by_joint_count(static_cast<int>(joints.dim(1)));  // record_joints: [T, J, 3]
}

// The spread of the bone lengths over the frames (joints, or features recovered to joints).
void add_bone_spread(const motion::Record& r, nlohmann::json& j) {
  motion::DoubleArray d;
  if (!motion::record_joints(r, d, "--bones")) return;
  const auto& skel = skeleton_of(d);
  const motion::BoneLengthSpread s = motion::bone_length_spread(skel, d);
  j["bone_cv_mean"] = s.mean_cv;
  j["bone_cv_worst"] = s.worst_cv;
  j["bone_worst"] = skel.joint_names[static_cast<size_t>(s.worst_bone)];
  j["bone_cv"] = s.cv;
}

// How far the root rises above standing (a jump's flight).
void add_root_rise(const motion::Record& r, nlohmann::json& j, double rise_m) {
  motion::DoubleArray d;
  if (!motion::record_joints(r, d, "--root")) return;
  if (d.dim(0) < 2) return;  // one frame: nothing to measure
  const auto rr = motion::root_rise(skeleton_of(d), d, rise_m);
  j["root_standing_m"] = rr.standing_m;
  j["root_standing_frames"] = rr.standing_frames;
  j["root_rise_max_m"] = rr.max_rise_m;
  j["root_rise_m"] = rise_m;
  j["root_rise_frames"] = rr.frames_above;
  j["root_rise_longest"] = rr.longest_above;
  j["airborne_frames"] = rr.airborne_frames;
}

std::string text_line(const nlohmann::json& j) {
  std::string s = fmt::format("{:>4}  {:<10} {:<8} {:<7} {}", j["index"].get<int64_t>(),
                              j["name"].get<std::string>().empty() ? "-" : j["name"].get<std::string>(),
                              j["kind"].get<std::string>(), j["dtype"].get<std::string>(),
                              motion::shape_str(j["shape"].get<motion::Shape>()));
  if (j.contains("n_frames")) s += fmt::format("  {:.2f} s at {:g} fps", j["seconds"].get<double>(), j["fps"].get<double>());
  if (j.contains("min")) s += fmt::format("  range [{:.4g}, {:.4g}]", j["min"].get<double>(), j["max"].get<double>());
  if (j["n_nonfinite"].get<int64_t>() > 0) s += fmt::format("  NONFINITE {}", j["n_nonfinite"].get<int64_t>());
  if (j["meta"].value("normalized", false)) s += "  normalized";
  if (j.contains("bone_cv_mean"))
    s += fmt::format("  bone std/mean {:.4f} (worst {:.4f}, {})", j["bone_cv_mean"].get<double>(),
                     j["bone_cv_worst"].get<double>(), j["bone_worst"].get<std::string>());
  if (j.contains("root_rise_max_m"))
    s += fmt::format("  root rise max {:.3f} m, {} frame(s) >= {:g} m (longest run {}), airborne {}",
                     j["root_rise_max_m"].get<double>(), j["root_rise_frames"].get<int64_t>(),
                     j["root_rise_m"].get<double>(), j["root_rise_longest"].get<int64_t>(),
                     j["airborne_frames"].get<int64_t>());
  if (j["meta"].contains("edits")) s += fmt::format("  edits {}", j["meta"]["edits"].size());
  const auto& caps = j["captions"];
  if (!caps.empty()) s += fmt::format("  \"{}\"{}", caps[0].get<std::string>(),
                                      caps.size() > 1 ? fmt::format(" (+{})", caps.size() - 1) : "");
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  return app::run("motion-info", [&] {
    auto cli = app::make_cli(
        "motion-info",
        "Prints one line per record: index, name, kind, dtype, shape, duration, value range, "
        "non-finite count and first caption; --json prints one JSON object per record instead.",
        "motion-features new_joints/012314.npy | motion-info --json");
    app::CommonOptions o;
    std::string in;
    bool json = false, bones = false, root = false;
    double rise_m = 0.10;
    app::add_input(*cli, in);
    app::add_output(*cli, o)->description("Output text file; - for stdout");
    app::add_split(*cli, o);
    app::add_log_level(*cli);
    cli->add_flag("--json", json, "JSON lines: one object per record");
    cli->add_flag("--bones", bones,
                  "Also the spread of each bone's length over the frames, std / mean (features are "
                  "recovered to joints first): its mean over the bones and the worst bone");
    cli->add_flag("--root", root,
                  "Also how far the root (pelvis) rises above its standing height (the 90th percentile of "
                  "its height over the frames with both feet down): the highest rise, the frames at least --rise above it and "
                  "their longest run, and the frames with every foot joint over 5 cm up (a jump's flight)");
    cli->add_option("--rise", rise_m, "Rise that --root counts frames above (m)")
        ->check(app::positive())
        ->capture_default_str();
    app::parse(*cli, argc, argv);

    auto src = app::open_input(in, o.split);
    motion::AtomicFile out(o.output, false);
    int64_t index = 0, n_frames = 0;
    app::for_each_record(*src, [&](motion::Record& r) {
      auto j = summarize(r, index++);
      if (bones) add_bone_spread(r, j);
      if (root) add_root_rise(r, j, rise_m);
      if (j.contains("n_frames")) n_frames += j["n_frames"].get<int64_t>();
      out.stream() << (json ? j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) : text_line(j)) << '\n';
    });
    if (!json) out.stream() << fmt::format("{} record(s), {} frame(s)\n", index, n_frames);
    out.commit();
    return 0;
  });
}

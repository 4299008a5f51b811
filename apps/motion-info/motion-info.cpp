// motion-info: a summary of the records of any input, as text or JSON lines.
#include <cmath>
#include <limits>

#include "common/app.h"
#include "common/args.h"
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

std::string text_line(const nlohmann::json& j) {
  std::string s = fmt::format("{:>4}  {:<10} {:<8} {:<7} {}", j["index"].get<int64_t>(),
                              j["name"].get<std::string>().empty() ? "-" : j["name"].get<std::string>(),
                              j["kind"].get<std::string>(), j["dtype"].get<std::string>(),
                              motion::shape_str(j["shape"].get<motion::Shape>()));
  if (j.contains("n_frames")) s += fmt::format("  {:.2f} s at {:g} fps", j["seconds"].get<double>(), j["fps"].get<double>());
  if (j.contains("min")) s += fmt::format("  range [{:.4g}, {:.4g}]", j["min"].get<double>(), j["max"].get<double>());
  if (j["n_nonfinite"].get<int64_t>() > 0) s += fmt::format("  NONFINITE {}", j["n_nonfinite"].get<int64_t>());
  if (j["meta"].value("normalized", false)) s += "  normalized";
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
    bool json = false;
    app::add_input(*cli, in);
    app::add_output(*cli, o)->description("Output text file; - for stdout");
    app::add_split(*cli, o);
    app::add_log_level(*cli);
    cli->add_flag("--json", json, "JSON lines: one object per record");
    app::parse(*cli, argc, argv);

    auto src = app::open_input(in, o.split);
    motion::AtomicFile out(o.output, false);
    int64_t index = 0, n_frames = 0;
    app::for_each_record(*src, [&](motion::Record& r) {
      const auto j = summarize(r, index++);
      if (j.contains("n_frames")) n_frames += j["n_frames"].get<int64_t>();
      out.stream() << (json ? j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) : text_line(j)) << '\n';
    });
    if (!json) out.stream() << fmt::format("{} record(s), {} frame(s)\n", index, n_frames);
    out.commit();
    return 0;
  });
}

// motion-parts: split 263-dim features into BiPO's six body parts and merge them back.
#include <fmt/ranges.h>

#include <algorithm>

#include "common/app.h"
#include "common/args.h"
#include "motion/io/file.h"
#include "motion/core/parts.h"
#include "common/record_io.h"

namespace {

// Columns of `a` [T, D] listed in `cols`, in order.
motion::FloatArray take_columns(const motion::FloatArray& a, const std::vector<int>& cols) {
  const int64_t n = a.dim(0), d = a.dim(1), k = static_cast<int64_t>(cols.size());
  motion::FloatArray out({n, k});
  for (int64_t t = 0; t < n; ++t)
    for (int64_t i = 0; i < k; ++i) out.data[t * k + i] = a.data[t * d + cols[i]];
  return out;
}

// Arrays [T, D_i] side by side: [T, sum D_i].
motion::FloatArray concat_columns(const std::vector<const motion::FloatArray*>& parts) {
  const int64_t n = parts.at(0)->dim(0);
  int64_t k = 0;
  for (const auto* p : parts) k += p->dim(1);
  motion::FloatArray out({n, k});
  for (int64_t t = 0; t < n; ++t) {
    float* dst = out.ptr() + t * k;
    for (const auto* p : parts) dst = std::copy_n(p->ptr() + t * p->dim(1), p->dim(1), dst);
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  return app::run("motion-parts", [&] {
    auto cli = app::make_cli(
        "motion-parts",
        "Splits features (T, 263) into the body parts Root 7, R_Leg 50, L_Leg 50, Backbone 60, "
        "R_Arm 60, L_Arm 60 (a 'parts' record, the parts side by side), and merges them back "
        "(shared joint 9 averaged). 'layout' prints the index table.",
        "motion-parts split new_joint_vecs/012314.npy -o parts.bipo && motion-parts merge parts.bipo -o f.npy");
    cli->require_subcommand(1);
    app::CommonOptions o;
    std::string in;
    std::vector<std::string> only;
    bool json = false;
    int layout_dim = 263;
    auto* split = cli->add_subcommand("split", "features -> parts (all six, or --part NAME ...)");
    auto* merge = cli->add_subcommand("merge", "parts (all six) -> features");
    auto* layout = cli->add_subcommand("layout", "Print the part index table");
    for (auto* sub : {split, merge}) {
      app::add_input(*sub, in);
      app::add_output(*sub, o);
      app::add_split(*sub, o);
    }
    split->add_option("--part", only, "Keep only these parts (the output cannot be merged)")->type_name("NAME");
    layout->add_flag("--json", json, "Print JSON");
    layout->add_option("--dim", layout_dim, "Feature dim: 263 (HumanML3D) or 251 (KIT-ML)");
    app::add_log_level(*cli);
    app::parse(*cli, argc, argv);

    if (layout->parsed()) {
      const auto& l = motion::PartLayout::by_feature_dim(layout_dim);
      nlohmann::json j = {{"layout", l.name}, {"feature_dim", l.feature_dim}, {"parts", nlohmann::json::array()}};
      for (int p = 0; p < l.n_parts(); ++p) {
        j["parts"].push_back({{"name", l.part_names[p]}, {"dim", l.part_dim(p)}, {"indices", l.indices[p]}});
        if (!json) fmt::print("{}\t{}\t{}\n", l.part_names[p], l.part_dim(p), fmt::join(l.indices[p], ","));
      }
      if (json) fmt::print("{}\n", j.dump());
      return 0;
    }

    auto src = app::open_input(in, o.split);
    auto sink = app::open_output(o.output);
    app::for_each_record(*src, [&](motion::Record& r) {
      if (split->parsed()) {
        app::require_kind(r, motion::RecordKind::kFeatures);
        const auto feats = r.floats();  // [T, D]
        if (feats.ndim() != 2)
          throw motion::Error(fmt::format("expected features [T, D], got {}", motion::shape_str(feats.shape)));
        app::require_finite(feats, "features");
        const auto& l = motion::PartLayout::by_feature_dim(static_cast<int>(feats.dim(1)));
        std::vector<std::string> names = only.empty() ? l.part_names : only;
        const auto parts = motion::split_parts(feats, l);  // n_parts x [T, D_p]
        std::vector<const motion::FloatArray*> chosen;
        std::vector<int> dims;
        for (const auto& n : names) {
          const int p = l.part_index(n);
          chosen.push_back(&parts[p]);
          dims.push_back(l.part_dim(p));
        }
        r.kind = motion::RecordKind::kParts;
        r.payload = motion::make_npy(concat_columns(chosen));  // [T, sum D_p]
        r.meta["layout"] = l.name;
        r.meta["parts"] = names;
        r.meta["part_dims"] = dims;
      } else {
        app::require_kind(r, motion::RecordKind::kParts);
        const auto all = r.floats();  // [T, sum D_p]
        const auto& l = motion::PartLayout::by_feature_dim(r.meta.value("layout", std::string("t2m")) == "kit" ? 251 : 263);
        if (r.meta.value("parts", std::vector<std::string>{}) != l.part_names)
          throw motion::Error(fmt::format("merge needs all parts [{}], got meta.parts {}",
                                          fmt::join(l.part_names, ", "), r.meta.value("parts", nlohmann::json()).dump()));
        int total = 0;
        for (int p = 0; p < l.n_parts(); ++p) total += l.part_dim(p);
        if (all.ndim() != 2 || all.dim(1) != total)
          throw motion::Error(fmt::format("expected parts [T, {}], got {}", total, motion::shape_str(all.shape)));
        app::require_finite(all, "parts");
        std::vector<motion::FloatArray> parts;
        for (int p = 0, c = 0; p < l.n_parts(); c += l.part_dim(p), ++p) {
          std::vector<int> cols(l.part_dim(p));
          for (int i = 0; i < l.part_dim(p); ++i) cols[i] = c + i;
          parts.push_back(take_columns(all, cols));
        }
        r.kind = motion::RecordKind::kFeatures;
        r.payload = motion::make_npy(motion::merge_parts(parts, l));
        for (const char* k : {"layout", "parts", "part_dims"}) r.meta.erase(k);
      }
      sink->write(r);
    });
    sink->close();
    return 0;
  });
}

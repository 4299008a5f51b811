// motion-tokenize: motion (features or joints: a .npy, a dataset folder or a record stream)
// -> token records, six code sequences of floor(T / 4) tokens per clip.
#include <CLI/CLI.hpp>

#include <chrono>
#include <cmath>
#include <fmt/format.h>

#include <filesystem>
#include <thread>

#include "common/app.h"
#include "bipo/device.h"
#include "bipo/error.h"
#include "bipo/model.h"
#include "bipo/tokenizer.h"
#include "motion/core/features.h"
#include "motion/stream/record_source.h"

int main(int argc, char** argv) {
  return app::run("motion-tokenize", [&] {
    CLI::App cli{"Turns motion into part token records (the BiPO tokenizer)."};
    std::string input = "-", output = "-", model, device = "cpu", split = "all";
    int threads = 0, batch = 64;
    bool stats = false;
    cli.add_option("input", input, "features/joints .npy, dataset folder or record stream (- = stdin)");
    cli.add_option("-o,--output", output, "token stream file (- = stdout)");
    cli.add_option("-m,--model", model, "tokenizer file (motion-train-vq / motion-import-vq) (default: " + bipo::default_tokenizer_path() + ")");
    cli.add_option("--device", device, "cpu, cuda or cuda:N");
    cli.add_option("--threads", threads, "torch intra-op threads (0 = all cores)")->check(CLI::NonNegativeNumber);
    cli.add_option("--split", split, "dataset split when the input is a folder");
    cli.add_option("--batch", batch, "records per forward pass")->check(CLI::PositiveNumber);
    cli.add_flag("--stats", stats, "At the end, print per part the codebook usage (distinct codes) and perplexity, and clips/s, on stderr");
    cli.set_version_flag("--version", BIPO_VERSION);
    CLI11_PARSE(cli, argc, argv);

    bipo::set_torch_threads(threads > 0 ? threads : static_cast<int>(std::thread::hardware_concurrency()));
    if (model.empty()) {
      model = bipo::default_tokenizer_path();
      if (!std::filesystem::exists(model))
        throw bipo::Error(fmt::format("no default tokenizer '{}' (set BIPO_MODELS_DIR or give -m FILE.tok)", model));
    }
    const bipo::Tokenizer tok = bipo::Tokenizer::load(model, bipo::parse_device(device));
    motion::RecordSource src(input, split);
    motion::RecordSink sink(output);
    std::vector<motion::Record> recs;
    std::vector<motion::FloatArray> feats;
    int64_t index = 0, n_clips = 0;
    const int n_parts = static_cast<int>(tok.config().parts.size());
    std::vector<std::vector<int64_t>> counts(n_parts);  // per part: uses of each code
    double busy_s = 0;
    auto flush = [&] {
      const auto t0 = std::chrono::steady_clock::now();
      const auto codes = tok.tokenize(feats, batch);
      busy_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      for (size_t i = 0; i < recs.size(); ++i) {
        sink.write(tok.token_record(recs[i], codes[i], feats[i].dim(0)));
        ++n_clips;
        if (!stats) continue;
        const auto& c = codes[i];  // [n_parts, L]
        for (int p = 0; p < n_parts; ++p) {
          auto& k = counts[p];
          for (int64_t l = 0; l < c.dim(1); ++l) {
            const int32_t id = c.data[p * c.dim(1) + l];
            if (id >= static_cast<int32_t>(k.size())) k.resize(id + 1, 0);
            ++k[id];
          }
        }
      }
      recs.clear();
      feats.clear();
    };
    while (auto r = src.next()) {
      const std::string what = fmt::format("{}: record {} ('{}')", src.what(), index++, r->name);
      motion::FloatArray f;
      if (r->kind == motion::RecordKind::kJoints) {
        f = motion::extract_features(r->floats());
      } else if (r->kind == motion::RecordKind::kFeatures) {
        if (r->meta.value("normalized", false))
          throw bipo::Error(what + ": features are normalized; give unnormalized features");
        f = r->floats();
      } else {
        throw bipo::Error(fmt::format("{}: expected features or joints, got {}", what,
                                      motion::record_kind_name(r->kind)));
      }
      if (f.ndim() != 2 || f.dim(1) != tok.normalizer().dim() || f.dim(0) < tok.frames_per_token())
        throw bipo::Error(fmt::format("{}: expected features [T >= {}, {}], got {}", what,
                                      tok.frames_per_token(), tok.normalizer().dim(),
                                      motion::shape_str(f.shape)));
      recs.push_back(std::move(*r));
      feats.push_back(std::move(f));
      if (static_cast<int>(recs.size()) >= batch) flush();
    }
    flush();
    sink.close();
    if (stats) {
      fmt::print(stderr, "motion-tokenize: {} clips, {:.1f} clips/s (model time {:.2f} s)\n", n_clips,
                 n_clips / std::max(busy_s, 1e-9), busy_s);
      for (int p = 0; p < n_parts; ++p) {
        int64_t used = 0, total = 0;
        double h = 0;
        for (auto v : counts[p]) used += v > 0, total += v;
        for (auto v : counts[p])
          if (v > 0) h -= (double(v) / total) * std::log(double(v) / total);
        fmt::print(stderr, "motion-tokenize: {:<8} codes used {:>4}/{} perplexity {:.1f}\n",
                   tok.config().parts[p].name, used, tok.config().parts[p].n_codes, std::exp(h));
      }
    }
    return 0;
  });
}

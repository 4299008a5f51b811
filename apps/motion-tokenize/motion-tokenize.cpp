// motion-tokenize: motion (features or joints: a .npy, a dataset folder or a record stream)
// -> token records, six code sequences of floor(T / 4) tokens per clip.
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <filesystem>
#include <thread>

#include "common/app.h"
#include "bipo/device.h"
#include "bipo/error.h"
#include "bipo/model.h"
#include "bipo/tokenizer.h"
#include "motion/features.h"
#include "motion/record.h"

int main(int argc, char** argv) {
  return app::run("motion-tokenize", [&] {
    CLI::App cli{"Turns motion into part token records (the BiPO tokenizer)."};
    std::string input = "-", output = "-", model, device = "cpu", split = "all";
    int threads = 0, batch = 64;
    cli.add_option("input", input, "features/joints .npy, dataset folder or record stream (- = stdin)");
    cli.add_option("-o,--output", output, "token stream file (- = stdout)");
    cli.add_option("-m,--model", model, "tokenizer file (motion-train-vq / motion-import-vq) (default: " + bipo::default_tokenizer_path() + ")");
    cli.add_option("--device", device, "cpu, cuda or cuda:N");
    cli.add_option("--threads", threads, "torch intra-op threads (0 = all cores)")->check(CLI::NonNegativeNumber);
    cli.add_option("--split", split, "dataset split when the input is a folder");
    cli.add_option("--batch", batch, "records per forward pass")->check(CLI::PositiveNumber);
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
    int64_t index = 0;
    auto flush = [&] {
      const auto codes = tok.tokenize(feats, batch);
      for (size_t i = 0; i < recs.size(); ++i)
        sink.write(tok.token_record(recs[i], codes[i], feats[i].dim(0)));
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
    return 0;
  });
}

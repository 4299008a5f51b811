// motion-detokenize: token records -> unnormalized feature records (parts decoded, merged with
// the shared joint averaged, denormalized with the tokenizer's statistics).
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <filesystem>
#include <thread>

#include "common/app.h"
#include "bipo/device.h"
#include "bipo/error.h"
#include "bipo/model.h"
#include "bipo/tokenizer.h"
#include "motion/stream/record_source.h"

int main(int argc, char** argv) {
  return app::run("motion-detokenize", [&] {
    CLI::App cli{"Turns part token records back into motion features."};
    std::string input = "-", output = "-", model, device = "cpu";
    int threads = 0, batch = 64;
    cli.add_option("input", input, "token record stream (- = stdin)");
    cli.add_option("-o,--output", output, "feature stream file, or .npy for one record (- = stdout)");
    cli.add_option("-m,--model", model, "the tokenizer that made the tokens (default: " + bipo::default_tokenizer_path() + ")");
    cli.add_option("--device", device, "cpu, cuda or cuda:N");
    cli.add_option("--threads", threads, "torch intra-op threads (0 = all cores)")->check(CLI::NonNegativeNumber);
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
    motion::RecordSource src(input);
    motion::RecordSink sink(output);
    std::vector<motion::Record> recs;
    std::vector<motion::Array<int32_t>> codes;
    int64_t index = 0;
    auto flush = [&] {
      const auto feats = tok.detokenize(codes, batch);
      for (size_t i = 0; i < recs.size(); ++i) {
        motion::Record out = motion::Record::features(recs[i].name, feats[i]);
        out.fps = recs[i].fps;
        out.captions = recs[i].captions;
        out.meta = recs[i].meta;
        out.meta.erase("n_frames");
        sink.write(out);
      }
      recs.clear();
      codes.clear();
    };
    while (auto r = src.next()) {
      tok.check_token_record(*r, fmt::format("{}: record {} ('{}')", src.what(), index++, r->name));
      codes.push_back(r->ints());
      recs.push_back(std::move(*r));
      if (static_cast<int>(recs.size()) >= batch) flush();
    }
    flush();
    sink.close();
    return 0;
  });
}

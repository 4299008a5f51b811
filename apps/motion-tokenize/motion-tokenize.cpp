// motion-tokenize: motion (features or joints: a .npy, a dataset folder or a record stream)
// -> token records, six code sequences of floor(T / 4) tokens per clip. An adapter over
// bipo::RecordTokenizer (bipo/token_records.h).
#include "bipo/token_records.h"
#include "common/app.h"
#include "common/args.h"
#include "common/bipo/model_args.h"
#include "common/record_io.h"

int main(int argc, char** argv) {
  return app::run("motion-tokenize", [&] {
    auto cli = app::make_cli("motion-tokenize", "Turns motion into part token records (the BiPO tokenizer).",
                             "motion-tokenize clip.npy -o clip.bipo\n"
                             "  motion-tokenize data/synthetic --split val --stats > val.bipo");
    app::CommonOptions o;
    std::string in;
    int batch = 64;
    bool stats = false;
    std::string shard;
    app::add_input(*cli, in);
    app::add_output(*cli, o);
    app::add_tokenizer_model(*cli, o, "Tokenizer file (motion-train-vq / motion-import-vq)");
    app::add_device(*cli, o);
    app::add_threads(*cli, o);
    app::add_split(*cli, o);
    app::add_log_level(*cli);
    app::add_shard(*cli, shard);
    cli->add_option("--batch", batch, "Records per forward pass")->check(CLI::PositiveNumber);
    cli->add_flag("--stats", stats, "At the end, print per part the codebook usage (distinct codes) and perplexity, "
                  "and clips/s, on stderr");
    app::parse(*cli, argc, argv);
    app::apply_threads(o);

    const bipo::Tokenizer tok = app::load_tokenizer(o);
    bipo::RecordTokenizer encoder(tok, batch);
    bipo::CodeUsage usage(tok.config());
    app::ShardedInput src(in, o.split, app::resolve_shard(shard));
    auto sink = app::open_output(o.output);
    int64_t n_clips = 0;
    auto write = [&](const std::vector<motion::Record>& recs) {
      for (const auto& r : recs) {
        sink->write(r);
        ++n_clips;
        if (stats) usage.add(r.ints());
      }
    };
    while (auto r = src.next()) write(encoder.add(std::move(*r), src.where(*r)));
    write(encoder.finish());
    sink->close();
    if (stats) {
      fmt::print(stderr, "motion-tokenize: {} clips, {:.1f} clips/s (model time {:.2f} s)\n", n_clips,
                 n_clips / std::max(encoder.busy_seconds(), 1e-9), encoder.busy_seconds());
      for (int p = 0; p < usage.n_parts(); ++p)
        fmt::print(stderr, "motion-tokenize: {:<8} codes used {:>4}/{} perplexity {:.1f}\n", tok.config().parts[p].name,
                   usage.used(p), tok.config().parts[p].n_codes, usage.perplexity(p));
    }
    return 0;
  });
}

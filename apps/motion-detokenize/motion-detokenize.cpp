// motion-detokenize: token records -> unnormalized feature records (parts decoded, merged with
// the shared joint averaged, denormalized with the tokenizer's statistics). An adapter over
// bipo::RecordDetokenizer (bipo/token_records.h).
#include "bipo/token_records.h"
#include "common/app.h"
#include "common/args.h"
#include "common/bipo/model_args.h"
#include "common/record_io.h"

int main(int argc, char** argv) {
  return app::run("motion-detokenize", [&] {
    auto cli = app::make_cli("motion-detokenize", "Turns part token records back into motion features.",
                             "motion-tokenize clip.npy | motion-detokenize -o recon.npy");
    app::CommonOptions o;
    std::string in;
    int batch = 64;
    app::add_input(*cli, in);
    app::add_output(*cli, o);
    app::add_tokenizer_model(*cli, o, "The tokenizer that made the tokens");
    app::add_device(*cli, o);
    app::add_threads(*cli, o);
    app::add_log_level(*cli);
    cli->add_option("--batch", batch, "Records per forward pass")->check(CLI::PositiveNumber);
    app::parse(*cli, argc, argv);
    app::apply_threads(o);

    const bipo::Tokenizer tok = app::load_tokenizer(o);
    bipo::RecordDetokenizer decoder(tok, batch);
    auto src = app::open_input(in);
    auto sink = app::open_output(o.output);
    for (int64_t index = 0; auto r = src->next(); ++index) {
      const std::string what = fmt::format("{}: record {} ('{}')", src->what(), index, r->name);
      for (const auto& rec : decoder.add(std::move(*r), what)) sink->write(rec);
    }
    for (const auto& rec : decoder.finish()) sink->write(rec);
    sink->close();
    return 0;
  });
}

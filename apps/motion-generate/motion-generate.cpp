// motion-generate: text -> BiPO motions (51 KV-cached AR steps + 25 refinement passes), written
// as features (default), joints or token records. An adapter over bipo::Generator.
#include <algorithm>

#include "bipo/error.h"
#include "bipo/generator.h"
#include "bipo/token_io.h"
#include "common/app.h"
#include "common/args.h"
#include "common/bipo/model_args.h"
#include "common/record_io.h"

int main(int argc, char** argv) {
  return app::run("motion-generate", [&] {
    auto cli = app::make_cli("motion-generate",
                             "Generates motions from captions with the BiPO transformer (by default the shipped "
                             "models/bipo.safetensors and its tokenizer). Prompts come from --text, --text-file (one "
                             "per line, optionally 'text#frames') or the captions of an input record stream. Writes "
                             "unnormalized feature records (T = 4 x tokens, 263 dims), which motion-render, "
                             "motion-export and motion-edit read; --as joints writes joint positions, --as tokens "
                             "the token records (pipe them into motion-detokenize).",
                             "motion-generate --text 'a person waves with the left hand' | motion-render -o wave.mp4\n"
                             "  motion-generate --text 'a person walks forward' --as tokens -o walk.bipo\n"
                             "  motion-generate --text 'a person jumps' --text-encoder clip:PATH/ViT-B-32.pt -o jump.bipo");
    app::CommonOptions o;
    app::ModelOptions m;
    bipo::GeneratorOptions go;
    std::string in, text_file, condition, shard;
    std::vector<std::string> texts;
    int64_t length = 0;
    cli->add_option("input", in, "Records whose first caption is the prompt")->type_name("IN");
    cli->add_option("--text", texts, "A prompt (repeatable)")->type_name("TEXT");
    cli->add_option("--text-file", text_file, "Prompts, one per line: 'text' or 'text#frames'")->check(CLI::ExistingFile);
    cli->add_option("--condition", condition, "Condition vectors (N, clip_dim) .npy, one prompt per row")
        ->check(CLI::ExistingFile);
    app::add_output(*cli, o);
    app::add_model_options(*cli, o, m);
    app::add_seed(*cli, o);
    app::add_threads(*cli, o);
    app::add_log_level(*cli);
    cli->add_option("--samples", go.samples, "Motions per prompt")->check(app::positive());
    app::add_sample_options(*cli, go.sample, "Skip the bidirectional refinement passes");
    cli->add_option("--length", length, "Force the length in frames (4..200; default: the model's END)")
        ->check(CLI::Range(4, 200));
    cli->add_option("--batch", go.batch, "Motions generated together (the output does not depend on it)")
        ->check(app::positive());
    app::add_shard(*cli, shard);
    app::add_output_kind(*cli, m, "Output: features (default, what motion-render reads), joints or tokens");
    app::parse(*cli, argc, argv);
    app::apply_threads(o);

    std::vector<bipo::Prompt> prompts;
    for (const auto& t : texts) {
      bipo::check_prompt(t);
      prompts.push_back({fmt::format("gen{:04}", prompts.size()), t, length});
    }
    if (!text_file.empty())
      for (auto& p : bipo::read_prompt_file(text_file, length, prompts.size())) prompts.push_back(std::move(p));
    if (!in.empty()) {
      auto src = app::open_input(in, o.split);
      app::for_each_record(*src, [&](motion::Record& r) {
        if (r.captions.empty()) throw motion::Error("record has no caption to use as a prompt");
        bipo::check_prompt(r.captions[0]);
        prompts.push_back({r.name, r.captions[0], length});
      });
    }
    if (!condition.empty()) {
      go.conditions = bipo::read_condition_rows(condition);
      go.conditions_name = condition;
      for (int64_t i = 0; i < go.conditions.size(0); ++i) prompts.push_back({fmt::format("cond{:04}", i), "", length, i});
    }
    if (prompts.empty()) throw bipo::Error("no prompt: give --text, --text-file, --condition or an input with captions");

    // A shard generates its block of the prompts; each motion's seed follows its prompt's place.
    const auto sh = app::resolve_shard(shard);
    const auto [p0, p1] = motion::shard_range(static_cast<int64_t>(prompts.size()), sh.index, sh.count);
    prompts = std::vector<bipo::Prompt>(prompts.begin() + p0, prompts.begin() + p1);
    go.first_index = p0;
    go.seed = o.seed;
    go.output = bipo::parse_motion_output(m.output);
    go.warn = [](const std::string& msg) { app::warn("{}", msg); };
    const bipo::Model model = app::load_model(o, m);
    const bool need_text = std::any_of(prompts.begin(), prompts.end(), [](const auto& p) { return p.condition_row < 0; });
    const bipo::Generator generator(model, need_text ? app::make_text_encoder(model, m) : nullptr, go);
    const auto out = prompts.empty() ? std::vector<motion::Record>{} : generator.generate(prompts);
    auto sink = app::open_output(o.output);
    for (const auto& r : out) sink->write(r);
    sink->close();
    return 0;
  });
}

// motion-generate: text -> BiPO motions (51 KV-cached AR steps + 25 refinement passes), written
// as features (default), joints or token records.
#include <algorithm>
#include <fstream>
#include <map>

#include "motion/core/features.h"
#include "motion/io/npy.h"

#include "bipo/error.h"
#include "bipo/generate.h"
#include "bipo/model.h"
#include "bipo/text_encoder.h"
#include "bipo/token_io.h"
#include "bipo/transformer.h"
#include "common/app.h"
#include "common/args.h"
#include "common/record_io.h"

namespace {
struct Prompt {
  std::string name, text;
  int64_t frames = 0;  // 0 = from END
  int64_t condition_row = -1;  // a row of --condition instead of text
};
}  // namespace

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
    std::string in, text_file, encoder, clip_vocab, tokenizer_path, as = "features", condition;
    std::vector<std::string> texts;
    int64_t samples = 1, length = 0, top_k = 0, batch = 32, n_head = 0;
    double temperature = 1.0;
    bool greedy = false, no_refine = false;
    cli->add_option("input", in, "Records whose first caption is the prompt")->type_name("IN");
    cli->add_option("--text", texts, "A prompt (repeatable)")->type_name("TEXT");
    cli->add_option("--text-file", text_file, "Prompts, one per line: 'text' or 'text#frames'")->check(CLI::ExistingFile);
    cli->add_option("--condition", condition, "Condition vectors (N, clip_dim) .npy, one prompt per row")
        ->check(CLI::ExistingFile);
    app::add_output(*cli, o);
    app::add_model(*cli, o)->description("BiPO transformer (default: " + bipo::default_model_path() + ")");
    cli->add_option("--tokenizer", tokenizer_path, "Tokenizer of the model (default: the one the model records, "
                    "beside it)")->type_name("FILE")->check(CLI::ExistingFile);
    app::add_seed(*cli, o);
    app::add_threads(*cli, o);
    app::add_log_level(*cli);
    cli->add_option("--text-encoder", encoder, "Text encoder: builtin, builtin:PATH, clip:PATH, clip-state:PATH "
                    "(default: the one the model was trained with)");
    cli->add_option("--clip-vocab", clip_vocab, "CLIP BPE vocabulary bpe_simple_vocab_16e6.txt.gz (default: beside "
                    "the clip:PATH weights)")->type_name("FILE")->check(CLI::ExistingFile);
    cli->add_option("--samples", samples, "Motions per prompt")->check(app::positive());
    cli->add_flag("--greedy", greedy, "Argmax decoding instead of sampling");
    cli->add_option("--temperature", temperature, "Softmax temperature")->check(CLI::PositiveNumber);
    cli->add_option("--top-k", top_k, "Sample among the k most likely tokens (0 = off)")->check(CLI::Range(0, 513));
    cli->add_flag("--no-refine", no_refine, "Skip the bidirectional refinement passes");
    cli->add_option("--length", length, "Force the length in frames (4..200; default: the model's END)")
        ->check(CLI::Range(4, 200));
    cli->add_option("--batch", batch, "Motions generated together")->check(app::positive());
    cli->add_option("--n-head", n_head, "Attention heads, for official .pth checkpoints (default 16)");
    cli->add_option("--as", as, "Output: features (default, what motion-render reads), joints or tokens")
        ->check(CLI::IsMember({"tokens", "features", "joints"}));
    app::parse(*cli, argc, argv);
    if (o.threads > 0) torch::set_num_threads(o.threads);

    std::vector<Prompt> prompts;
    for (size_t i = 0; i < texts.size(); ++i) {
      bipo::check_prompt(texts[i]);
      prompts.push_back({fmt::format("gen{:04}", prompts.size()), texts[i], length});
    }
    if (!text_file.empty()) {
      std::ifstream f(text_file);
      std::string line;
      for (int64_t n = 1; std::getline(f, line); ++n) {
        if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
        try {
          auto [t, frames] = bipo::parse_prompt_line(line);
          prompts.push_back({fmt::format("gen{:04}", prompts.size()), t, frames ? frames : length});
        } catch (const bipo::Error& e) {
          throw bipo::Error(fmt::format("'{}': line {}: {}", text_file, n, e.what()));
        }
      }
    }
    if (!in.empty()) {
      auto src = app::open_input(in, o.split);
      app::for_each_record(*src, [&](motion::Record& r) {
        if (r.captions.empty()) throw motion::Error("record has no caption to use as a prompt");
        bipo::check_prompt(r.captions[0]);
        prompts.push_back({r.name, r.captions[0], length});
      });
    }
    torch::Tensor cond_rows;
    if (!condition.empty()) {
      const auto a = motion::read_npy_f32(condition);
      if (a.ndim() != 2 || a.dim(0) < 1)
        throw bipo::Error(fmt::format("'{}': conditions must be (N, D), got {}", condition, motion::shape_str(a.shape)));
      cond_rows = torch::from_blob(const_cast<float*>(a.ptr()), {a.dim(0), a.dim(1)}, torch::kFloat).clone();
      for (int64_t i = 0; i < a.dim(0); ++i) prompts.push_back({fmt::format("cond{:04}", i), "", length, i});
    }
    if (prompts.empty()) throw bipo::Error("no prompt: give --text, --text-file, --condition or an input with captions");

    bipo::keep_freed_memory();
    const bipo::Model bm = bipo::load_model(o.model, tokenizer_path, as != "tokens", n_head);
    auto model = bm.transformer;
    if (cond_rows.defined() && cond_rows.size(1) != model->config().clip_dim)
      throw bipo::Error(fmt::format("'{}': conditions are {}-dim, the model expects {}", condition, cond_rows.size(1),
                                    model->config().clip_dim));
    const bool need_text = std::any_of(prompts.begin(), prompts.end(), [](const Prompt& p) { return p.condition_row < 0; });
    std::string mismatch;
    auto enc = need_text ? bm.make_text_encoder(encoder, clip_vocab, "cpu", &mismatch) : nullptr;
    if (!mismatch.empty()) app::warn("{}", mismatch);
    // Jobs: (prompt, sample); a batch holds jobs with the same forced length.
    struct Job { size_t prompt; int64_t sample; };
    std::map<int64_t, std::vector<Job>> by_length;
    for (size_t p = 0; p < prompts.size(); ++p)
      for (int64_t s = 0; s < samples; ++s) by_length[prompts[p].frames / 4].push_back({p, s});
    std::vector<motion::Record> out(prompts.size() * samples);
    uint64_t batch_index = 0;
    for (auto& [tokens_len, jobs] : by_length) {
      if (tokens_len > model->config().max_tokens())
        throw bipo::Error(fmt::format("length {} frames is more than the model's {} tokens", tokens_len * 4,
                                      model->config().max_tokens()));
      for (size_t b0 = 0; b0 < jobs.size(); b0 += batch, ++batch_index) {
        const size_t b1 = std::min(jobs.size(), b0 + static_cast<size_t>(batch));
        std::vector<torch::Tensor> conds;
        for (size_t j = b0; j < b1; ++j) {
          const auto& pr = prompts[jobs[j].prompt];
          conds.push_back(pr.condition_row >= 0 ? cond_rows[pr.condition_row] : enc->encode({pr.text})[0]);
        }
        bipo::SampleOptions so;
        so.seed = o.seed * 1000003ULL + batch_index;
        so.greedy = greedy;
        so.temperature = temperature;
        so.top_k = top_k;
        so.refine = !no_refine;
        so.length = tokens_len;
        const auto r = bipo::generate(model, torch::stack(conds), so);
        for (size_t j = b0; j < b1; ++j) {
          const auto& job = jobs[j];
          const auto& pr = prompts[job.prompt];
          int64_t L = r.lengths[j - b0].item<int64_t>();
          const std::string name = samples > 1 ? fmt::format("{}_{}", pr.name, job.sample) : pr.name;
          if (L < 1) {
            app::warn("'{}': the model ended the motion at once; keeping its first token", name);
            L = 1;
          }
          auto rec = bipo::record_from_tokens(name, bipo::cut_tokens(r.tokens[j - b0], L));
          if (!pr.text.empty()) rec.captions = {pr.text};
          const std::string tok_hash = bm.tokenizer ? bm.tokenizer->hash() : bm.tokenizer_hash();
          if (!tok_hash.empty()) rec.meta["tokenizer"] = tok_hash;
          rec.meta["generator"] = {{"model", bm.path}, {"seed", o.seed}, {"sample", job.sample},
                                   {"text_encoder", enc ? enc->name() : "condition"}, {"greedy", greedy}, {"refine", !no_refine}};
          out[job.prompt * samples + job.sample] = std::move(rec);
        }
      }
    }
    if (as != "tokens") {
      // Decode in one batched pass; features are unnormalized [4 L, 263], joints [4 L, 22, 3].
      std::vector<motion::Array<int32_t>> codes;
      for (const auto& r : out) codes.push_back(r.ints());
      const auto feats = bm.tokenizer->detokenize(codes);
      for (size_t i = 0; i < out.size(); ++i) {
        motion::Record rec = as == "joints" ? motion::Record::joints(out[i].name, motion::recover_joints(feats[i]))
                                            : motion::Record::features(out[i].name, feats[i]);
        rec.fps = out[i].fps;
        rec.captions = out[i].captions;
        rec.meta = out[i].meta;
        rec.meta.erase("n_frames");
        out[i] = std::move(rec);
      }
    }
    auto sink = app::open_output(o.output);
    for (auto& r : out) sink->write(r);
    sink->close();
    return 0;
  });
}

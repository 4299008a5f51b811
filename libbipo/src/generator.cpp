#include "bipo/generator.h"

#include <fmt/format.h>

#include <fstream>
#include <map>

#include "bipo/error.h"
#include "bipo/token_io.h"

namespace bipo {

std::vector<Prompt> read_prompt_file(const std::string& path, int64_t frames, size_t first_index) {
  std::ifstream f(path);
  if (!f) throw Error(fmt::format("'{}': cannot open the prompt file", path));
  std::vector<Prompt> prompts;
  std::string line;
  for (int64_t n = 1; std::getline(f, line); ++n) {
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    try {
      auto [t, len] = parse_prompt_line(line);
      prompts.push_back({fmt::format("gen{:04}", first_index + prompts.size()), t, len ? len : frames});
    } catch (const Error& e) {
      throw Error(fmt::format("'{}': line {}: {}", path, n, e.what()));
    }
  }
  return prompts;
}

uint64_t record_seed(uint64_t seed, int64_t index, int64_t sample) {
  uint64_t z = seed;
  for (uint64_t v : {static_cast<uint64_t>(index), static_cast<uint64_t>(sample)}) {
    z += 0x9e3779b97f4a7c15ULL * (v + 1);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    z ^= z >> 31;
  }
  return z;
}

void GeneratorOptions::validate() const {
  if (samples < 1) throw Error(fmt::format("generate: samples {} is not >= 1", samples));
  if (batch < 1) throw Error(fmt::format("generate: batch {} is not >= 1", batch));
  if (conditions.defined() && (conditions.dim() != 2 || conditions.size(0) < 1))
    throw Error(fmt::format("'{}': conditions must be (N, D), got {}", conditions_name,
                            motion::shape_str(conditions.sizes().vec())));
}

Generator::Generator(Model model, std::shared_ptr<TextEncoder> text, GeneratorOptions options)
    : model_(std::move(model)), text_(std::move(text)), opts_(std::move(options)) {
  opts_.validate();
  const int64_t clip_dim = model_.transformer->config().clip_dim;
  if (opts_.conditions.defined() && opts_.conditions.size(1) != clip_dim)
    throw Error(fmt::format("'{}': conditions are {}-dim, the model expects {}", opts_.conditions_name,
                            opts_.conditions.size(1), clip_dim));
  if (opts_.output != MotionOutput::kTokens && !model_.tokenizer)
    throw Error(fmt::format("decoding needs the model's tokenizer: no tokenizer beside '{}' (give --tokenizer "
                            "FILE.tok, or write tokens)", model_.path));
}

std::vector<motion::Record> Generator::generate(const std::vector<Prompt>& prompts) const {
  if (prompts.empty()) throw Error("no prompt: give --text, --text-file, --condition or an input with captions");
  for (const auto& p : prompts) {
    if (p.condition_row < 0) {
      check_prompt(p.text);
      if (!text_) throw Error(fmt::format("prompt '{}': a text prompt needs a text encoder", p.name));
    } else if (!opts_.conditions.defined() || p.condition_row >= opts_.conditions.size(0)) {
      throw Error(fmt::format("prompt '{}': no condition row {} in '{}'", p.name, p.condition_row,
                              opts_.conditions_name));
    }
  }
  auto model = model_.transformer;
  const int64_t samples = opts_.samples;
  // Jobs: (prompt, sample); a batch holds jobs with the same forced length.
  struct Job {
    size_t prompt;
    int64_t sample;
  };
  std::map<int64_t, std::vector<Job>> by_length;
  for (size_t p = 0; p < prompts.size(); ++p)
    for (int64_t s = 0; s < samples; ++s) by_length[prompts[p].frames / 4].push_back({p, s});
  std::vector<motion::Record> out(prompts.size() * samples);
  const std::string tok_hash = model_.tokenizer ? model_.tokenizer->hash() : model_.tokenizer_hash();
  for (auto& [tokens_len, jobs] : by_length) {
    if (tokens_len > model->config().max_tokens())
      throw Error(fmt::format("length {} frames is more than the model's {} tokens", tokens_len * 4,
                              model->config().max_tokens()));
    for (size_t b0 = 0; b0 < jobs.size(); b0 += opts_.batch) {
      const size_t b1 = std::min(jobs.size(), b0 + static_cast<size_t>(opts_.batch));
      std::vector<torch::Tensor> conds;
      for (size_t j = b0; j < b1; ++j) {
        const auto& pr = prompts[jobs[j].prompt];
        conds.push_back(pr.condition_row >= 0 ? opts_.conditions[pr.condition_row] : text_->encode({pr.text})[0]);
      }
      SampleOptions so = opts_.sample;
      so.seed = opts_.seed;
      so.length = tokens_len;
      so.row_seeds.clear();
      for (size_t j = b0; j < b1; ++j)
        so.row_seeds.push_back(record_seed(opts_.seed, opts_.first_index + static_cast<int64_t>(jobs[j].prompt),
                                           jobs[j].sample));
      const auto r = bipo::generate(model, torch::stack(conds), so);
      for (size_t j = b0; j < b1; ++j) {
        const auto& job = jobs[j];
        const auto& pr = prompts[job.prompt];
        const int64_t L = r.lengths[j - b0].item<int64_t>();
        const std::string name = samples > 1 ? fmt::format("{}_{}", pr.name, job.sample) : pr.name;
        // L = 0 (END first): the official evaluation's single token 1 (cut_tokens).
        if (L < 1 && opts_.warn)
          opts_.warn(fmt::format("'{}': the model ended the motion at once; writing one token", name));
        auto rec = record_from_tokens(name, cut_tokens(r.tokens[j - b0], L));
        if (!pr.text.empty()) rec.captions = {pr.text};
        if (!tok_hash.empty()) rec.meta["tokenizer"] = tok_hash;
        rec.meta["generator"] = {{"model", model_.path},
                                 {"seed", opts_.seed},
                                 {"sample", job.sample},
                                 {"text_encoder", pr.condition_row < 0 ? text_->name() : "condition"},
                                 {"greedy", so.greedy},
                                 {"refine", so.refine}};
        out[job.prompt * samples + job.sample] = std::move(rec);
      }
    }
  }
  if (opts_.output != MotionOutput::kTokens) {
    // Decoded one motion at a time (batched kernels round differently with the batch size, and
    // the output must not depend on it); features are unnormalized [4 L, 263], joints [4 L, 22, 3].
    for (auto& r : out) r = decoded_record(r, model_.tokenizer->detokenize(r.ints()), opts_.output);
  }
  return out;
}

}  // namespace bipo

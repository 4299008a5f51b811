// Record-level text-to-motion: prompts in, motion records out. This is what motion-generate (and
// the Python module) call; bipo/generate.h is the token-level sampler under it.
//
// Each prompt gives `samples` motions, named after the prompt ("<name>_<s>" when samples > 1),
// in prompt order. Prompts with the same forced length are batched together, `batch` at a time.
// Motion s of prompt i samples from its own streams, seeded with record_seed(seed, first_index +
// i, s): the same seed gives the same motion whatever the batch size, the other prompts or the
// shard it runs in. Records carry the caption, meta["tokenizer"] and meta["generator"] (model,
// seed, sample, text encoder, greedy, refine).
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "bipo/editor.h"
#include "bipo/generate.h"
#include "bipo/model.h"
#include "bipo/text_encoder.h"
#include "motion/core/record.h"

namespace bipo {

// The sampling seed of record `index` (its place in the whole input), motion `sample` of it.
uint64_t record_seed(uint64_t seed, int64_t index, int64_t sample = 0);

struct Prompt {
  std::string name;            // the output record's name
  std::string text;            // the caption ("" with a condition row)
  int64_t frames = 0;          // forced length in frames (rounded down to tokens); 0 = the model's END
  int64_t condition_row = -1;  // a row of GeneratorOptions::conditions instead of text
};

// The prompts of a --text-file: one per line, "text" or "text#frames" (blank lines skipped),
// named gen<NNNN> from `first_index` on; `frames` is the length of lines without one. Errors
// name the file and the line.
std::vector<Prompt> read_prompt_file(const std::string& path, int64_t frames = 0, size_t first_index = 0);

struct GeneratorOptions {
  SampleOptions sample;  // greedy, temperature, top_k, refine; seed and length are set per batch
  uint64_t seed = 0;
  int64_t samples = 1;  // motions per prompt (>= 1)
  int64_t batch = 32;   // motions generated together (>= 1)
  MotionOutput output = MotionOutput::kFeatures;
  int64_t first_index = 0;  // the place of prompts[0] in the whole input (a shard's first record)
  torch::Tensor conditions;  // [N, clip_dim] rows for Prompt::condition_row
  std::string conditions_name = "conditions";
  // Warnings (a motion that ended at once); default: none.
  std::function<void(const std::string&)> warn;

  // Throws bipo::Error naming the field.
  void validate() const;
};

class Generator {
 public:
  // `text` may be null when every prompt uses a condition row. Features and joints need the
  // model's tokenizer. Throws bipo::Error on bad options or a condition dim that is not the
  // model's clip_dim.
  Generator(Model model, std::shared_ptr<TextEncoder> text, GeneratorOptions options);
  // Throws bipo::Error on an empty prompt list, a bad caption, a length over the model's
  // block, a condition row that does not exist or a text prompt without a text encoder.
  std::vector<motion::Record> generate(const std::vector<Prompt>& prompts) const;

  const Model& model() const { return model_; }

 private:
  Model model_;
  std::shared_ptr<TextEncoder> text_;
  GeneratorOptions opts_;
};

}  // namespace bipo

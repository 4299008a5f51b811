// The flags of the tools that run BiPO models (motion-generate, motion-edit, motion-tokenize,
// motion-detokenize, ...), each registered by one function so that it is spelled and documented
// the same everywhere, and the loading that goes with them. Part of app_bipo (links libbipo).
#pragma once

#include <CLI/CLI.hpp>

#include <cstdint>
#include <memory>
#include <string>

#include "bipo/dist.h"
#include "bipo/editor.h"
#include "bipo/generate.h"
#include "bipo/model.h"
#include "bipo/text_encoder.h"
#include "bipo/tokenizer.h"
#include "common/args.h"

namespace app {

struct ModelOptions {
  std::string tokenizer;     // --tokenizer
  std::string text_encoder;  // --text-encoder ("" = the one the model was trained with)
  std::string clip_vocab;    // --clip-vocab
  int64_t n_head = 0;        // --n-head (official .pth checkpoints)
  std::string output = "features";  // --as
};

// --model (default: the shipped transformer), --tokenizer, --text-encoder, --clip-vocab, --n-head.
void add_model_options(CLI::App& cli, CommonOptions& o, ModelOptions& m);
// --greedy, --temperature, --top-k and --no-refine into `so`; `no_refine_help` documents the last.
void add_sample_options(CLI::App& cli, bipo::SampleOptions& so, const std::string& no_refine_help);
// --refine-passes K (bipo::SampleOptions::refine_passes); part of add_sample_options.
CLI::Option* add_refine_passes(CLI::App& cli, int64_t& passes);
// --as features|joints|tokens into m.output.
CLI::Option* add_output_kind(CLI::App& cli, ModelOptions& m, const std::string& help);
// -m/--model FILE.tok into o.model (default: the shipped tokenizer).
CLI::Option* add_tokenizer_model(CLI::App& cli, CommonOptions& o, const std::string& help);

// --threads: N > 0 sets torch's intra-op threads; 0 leaves torch's default (all cores).
void apply_threads(const CommonOptions& o);
// The model of --model / --tokenizer / --n-head, with its tokenizer unless the output is tokens;
// also tells malloc to keep freed memory for the decoding loops.
bipo::Model load_model(const CommonOptions& o, const ModelOptions& m);
// The text encoder of --text-encoder / --clip-vocab for `model` (a hash that differs from the
// recorded one is a warning).
std::shared_ptr<bipo::TextEncoder> make_text_encoder(const bipo::Model& model, const ModelOptions& m);
// The tokenizer of -m (o.model; "" = the shipped one) on --device.
bipo::Tokenizer load_tokenizer(const CommonOptions& o);

struct DistOptions {
  std::string url;       // --dist-url tcp://HOST:PORT (with srun)
  double timeout = 300;  // --dist-timeout seconds
};
// --dist-url and --dist-timeout.
void add_dist_options(CLI::App& cli, DistOptions& d);
// The job this process belongs to (RANK/WORLD_SIZE/... or SLURM_*; docs/distributed.md): a
// joined group when there are several ranks, else null (a single process, as without them).
std::shared_ptr<bipo::DistGroup> join_dist(const DistOptions& d);

}  // namespace app

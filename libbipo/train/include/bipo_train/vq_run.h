// A whole tokenizer (part VQ-VAE) training run, as motion-train-vq drives it: windows from a
// dataset folder (motion::Loader), validation, the run folder, exact resume, and data-parallel
// training. VQTrainer (vq_trainer.h) is the step under it.
//
// Run folder: last.tok / best.tok (tokenizers; best by validation MPJPE), last.state (resume),
// log.csv (a live log) and loss.png.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "bipo/dist.h"
#include "bipo/vqvae.h"
#include "bipo_train/vq_trainer.h"

namespace bipo_train {

// What the progress callback gets after every step.
struct VQRunProgress {
  const StepStats* step = nullptr;
  int64_t total = 0;
  double elapsed_s = 0;  // scaled to the whole run from this process's rate (after a resume)
  std::vector<std::string> part_names;
};

struct VQRunOptions {
  std::string data;     // dataset folder (HumanML3D layout, Mean.npy/Std.npy inside)
  std::string run_dir;  // the run folder
  bool resume = false;  // continue exactly from run_dir/last.tok + last.state (the recorded recipe)
  bipo::VQConfig config;  // the architecture of a new run
  VQTrainOptions train;   // the recipe of a new run
  // With train.parts (a new run): the tokenizer file whose other parts are kept. They take
  // its weights, codebooks and part configuration (`config`'s entries for them are replaced);
  // the trained parts start from fresh weights drawn as in a run of every part with the same
  // seed. Its normalization must equal the dataset's, and its down-sampling, depth, dilation
  // and EMA decay `config`'s, or the run stops naming the file and the first difference.
  std::string init;
  int eval_every = 1000;  // validate and save every N iterations (and at the end)
  std::string val_split = "val";
  int val_clips = 64;  // the first N clips of val_split
  int log_every = 1;   // CSV row every N iterations
  std::string device = "cpu";
  // Data-parallel over the ranks of `dist` (null: one process): every rank draws the same
  // global batches and trains on its equal slice (VQTrainer::set_dist); rank 0 alone validates
  // and writes the run folder; the ranks first compare their recipe, model and data.
  std::shared_ptr<bipo::DistGroup> dist;
  // Messages and progress (rank 0 only); default: none.
  std::function<void(const std::string&)> log;
  std::function<void(const VQRunProgress&)> progress;
};

struct VQRunResult {
  int64_t iterations = 0;
  double best_mpjpe_mm = 0;
  std::string last;  // the last tokenizer written
};

// Throws bipo::Error naming the file or the field on bad inputs or a damaged resume state.
VQRunResult run_vq_training(VQRunOptions options);

// A run's validation on a tokenizer file (e.g. a shipped one, or best.tok of an older run whose
// log lacks the aligned MPJPE): validate_tokenizer() on the first `val_clips` clips of
// `val_split` of the dataset folder `data`. Throws bipo::Error naming the file on a bad
// tokenizer or dataset, or when no clip of the split is long enough for one token.
ValStats validate_tokenizer_file(const std::string& tokenizer, const std::string& data,
                                 const std::string& val_split = "val", int val_clips = 64,
                                 const std::string& device = "cpu");

}  // namespace bipo_train

// A whole BiPO transformer training run, as motion-train-bipo (and scripts) drive it: the inputs
// (a dataset folder, feature records tokenized once with a tokenizer and cached, or token
// records), the caption cache, validation, checkpoints, exact resume, the CSV log and the loss
// plot. bipo::TransformerTrainer (transformer_training.h) is the step under it.
//
// Run folder (TransformerRunOptions::run_dir): last.safetensors + last.state (exact resume),
// best.safetensors (lowest validation loss), log.csv (a live log), loss.png and the caches.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

#include "bipo/dist.h"
#include "bipo/transformer.h"
#include "bipo_train/transformer_training.h"

namespace bipo {

// What the progress callback gets every log_every iterations.
struct TransformerRunProgress {
  int64_t iteration = 0, iters = 0;
  double elapsed_s = 0;  // scaled to the whole run from this process's rate (after a resume)
  double loss = 0;       // mean training loss since the last report
  double loss_ar = 0, loss_bi = 0, lr = 0;  // of the last step
};

struct TransformerRunOptions {
  std::string input;           // dataset folder, feature or token records ("-" = stdin)
  std::string split = "train";  // split of a dataset-folder input
  std::string output;           // -o: the best model (the last one without validation)
  std::string run_dir;          // "" = <output>.run
  std::string cache_dir;        // token and caption caches; "" = run_dir
  std::string tokenizer;        // .tok for feature inputs; recorded in the model
  std::string text_encoder = "builtin";
  std::string val_input;        // validation records; "" = the input folder's val_split
  std::string val_split = "val";  // "" = no validation from the input folder
  int64_t val_items = 256;      // the first N validation clips
  std::string csv;              // also write the CSV log here
  TransformerConfig config;     // the model (clip_dim comes from the text encoder)
  TransformerTrainOptions train;  // the recipe (train.seed is set from `seed`)
  int64_t iters = 300000, batch = 64, save_every = 10000;
  int64_t eval_every = 0;       // 0 = save_every
  int64_t log_every = 100;
  uint64_t seed = 0;
  // Continue exactly from run_dir/last.* with the recorded recipe (iters may raise the total;
  // iters_given says whether it was given).
  bool resume = false;
  bool iters_given = false;

  // Data-parallel over the ranks of `dist` (null: one process). `batch` stays the global batch:
  // rank r trains on its rank_slice() of every global batch, drawn in the order one process
  // would use, and the gradients are averaged (TransformerTrainer::set_dist). Rank 0 alone
  // validates and writes the run folder and `output`; the ranks first compare their resolved
  // recipe, model and data, and refuse to start when one differs.
  std::shared_ptr<DistGroup> dist;

  // Messages (info lines) and progress reports; default: none. In a distributed run only rank
  // 0 reports.
  std::function<void(const std::string&)> log;
  std::function<void(const TransformerRunProgress&)> progress;

  // Throws bipo::Error naming the field.
  void validate() const;
};

struct TransformerRunResult {
  int64_t iterations = 0;
  double best_val_loss = 0;  // +inf without validation
  std::string output;        // the file written
};

// Runs (or resumes) the training. Throws bipo::Error naming the file or the record on bad
// inputs, a damaged or foreign resume state, or a tokenizer that differs from the run's.
TransformerRunResult run_transformer_training(TransformerRunOptions options);

}  // namespace bipo

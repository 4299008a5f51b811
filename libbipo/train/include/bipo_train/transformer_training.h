// Training the BiPO transformer with the official recipe (train_BiPO_trans_deterministic_prob_bi.py,
// bipo-model.md §4): pkeep corruption of the inputs, an AR pass and a bidirectional pass per step
// (the latter with 50-100% extra masking per sample and part), Partial Occlusion in both, the
// hybrid loss, AdamW (0.5, 0.9) and a multi-step schedule. Every choice is an option, so that the
// paper's ablation (baseline / +BA / +PO / +BA+PO) is one flag each.
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <string>
#include <vector>

#include "bipo/dist.h"
#include "bipo/transformer.h"

namespace bipo {

struct TransformerTrainOptions {
  bool bidirectional = true;    // BA: the bidirectional pass and its loss
  bool occlusion = true;        // PO: Partial Occlusion in both passes
  double occlusion_prob = 0.2;  // the code's value (the paper's text says 0.4)
  double lambda = 0.5;          // loss = (1 - lambda) AR + lambda Bi (AR alone when BA is off)
  double bi_mask_min = 0.5;     // extra masking ratio of the bidirectional pass, U(min, max)
  double bi_mask_max = 1.0;
  double pkeep = 0.4;           // input tokens kept, the others become MASK; 1 = no corruption
  double lr = 1e-4;
  double beta1 = 0.5, beta2 = 0.9;
  double weight_decay = 1e-6;
  std::vector<int64_t> milestones = {150000};  // MultiStepLR
  double gamma = 0.05;
  uint64_t seed = 123;
  // Gradient accumulation: a step runs its batch in chunks of at most this many rows, each
  // chunk's loss weighted by its share of the rows, then one optimizer step. The draws are per
  // global row and the occlusion choice per step, so the update is the whole batch's up to float
  // summation order (dropout aside). 0 = the whole batch at once.
  int64_t micro_batch = 0;

  // Throws bipo::Error naming the field and its value.
  void validate() const;
};

// One batch. targets [B, 6, block_size] int64: per part the codes, END, then PAD (the dataset
// layout: token_len codes + END, padded to 51). clip [B, clip_dim]. In a distributed step this
// is one rank's slice of the global batch, whose first row is global row `first_sample`.
struct TransformerBatch {
  torch::Tensor targets;
  torch::Tensor clip;
  int64_t first_sample = 0;
};

struct TransformerStepStats {
  double loss = 0, loss_ar = 0, loss_bi = 0;  // summed over parts
  double lr = 0;
};

// The official per-part loss: cross-entropy per position with PAD ignored; each sample's mean
// over all positions rescaled by positions / non-zero-loss positions; mean over the batch.
// logits [B, T, 513], targets [B, T] -> scalar.
torch::Tensor part_token_loss(const torch::Tensor& logits, const torch::Tensor& targets);

// Random draws do not depend on how a batch is split over ranks: the pkeep corruption and the
// bidirectional masking of global row i at iteration k come from a generator seeded with
// (seed, k, i); the Partial Occlusion choice (one per batch) from (seed, k). Only dropout uses
// torch's default generator.
class TransformerTrainer {
 public:
  TransformerTrainer(BipoTransformer model, TransformerTrainOptions opts);
  // Data-parallel: every step's gradients (and reported losses) are summed over the ranks of
  // `dist`, each weighted by its share of `global_batch` rows, so that the update is the one of a
  // single process on the whole batch. Rank 0's weights are broadcast now.
  void set_dist(std::shared_ptr<DistGroup> dist, int64_t global_batch);
  TransformerStepStats step(const TransformerBatch& batch);
  int64_t iteration() const { return iteration_; }
  double current_lr() const;
  torch::optim::AdamW& optimizer() { return *optimizer_; }

  // Validation losses without updates: eval mode (no dropout, no occlusion), clean AR inputs
  // (no pkeep corruption) and, with BA, the bidirectional pass under a masking drawn from a
  // generator seeded with `seed` (the same masks at every validation). loss = the training mix.
  TransformerStepStats evaluate(const TransformerBatch& batch, uint64_t seed = 0);

  // Exact resume: iteration, this trainer's generator, torch's default CPU generator (dropout)
  // and the optimizer state; `extra` bytes (the caller's sampler state) travel with them.
  // Written atomically; load_state throws bipo::Error naming the file on a bad or foreign state.
  void save_state(const std::string& path, const std::string& extra = "") const;
  std::string load_state(const std::string& path);

  // The inputs of both passes for a batch: pkeep corruption (MASK elsewhere) of targets[:, :, :-1],
  // drawn for global rows first_sample.. at the current iteration.
  torch::Tensor corrupt(const torch::Tensor& targets, int64_t first_sample = 0);
  // The bidirectional pass's extra masking: ids [B, 6, t] -> (masked ids, visible [B, 6, t]),
  // drawn from (base_seed, the current iteration, row).
  std::pair<torch::Tensor, torch::Tensor> bi_mask(const torch::Tensor& ids, int64_t first_sample = 0);

 private:
  BipoTransformer model_;
  TransformerTrainOptions opts_;
  std::unique_ptr<torch::optim::AdamW> optimizer_;
  std::pair<torch::Tensor, torch::Tensor> bi_mask_seeded(const torch::Tensor& ids, uint64_t base, int64_t step,
                                                        int64_t first_sample);
  torch::Generator draws(uint64_t base, int64_t step, int64_t row, uint64_t stream) const;
  torch::Generator gen_;
  int64_t iteration_ = 0;
  std::shared_ptr<DistGroup> dist_;
  int64_t global_batch_ = 0;
};

}  // namespace bipo

// Training the part VQ-VAEs with the official recipe (spec 2.5): SmoothL1 reconstruction per
// part, 0.5 x velocity loss, 0.02 x commitment, AdamW (0.9, 0.99), linear warm-up, step decay,
// EMA-reset codebooks. Unlike the official script, the full state (weights, quantizer EMA
// accumulators, optimizer moments, noise generator, iteration) is saved, so a run resumes
// exactly.
#pragma once

#include <torch/torch.h>

#include <array>

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "bipo/dist.h"
#include "bipo/tokenizer.h"
#include "motion/core/array.h"

namespace bipo_train {

struct VQTrainOptions {
  int batch_size = 256;
  int window = 64;                      // frames per training window
  int64_t warmup = 1000;                // warm-up iterations 1..warmup-1, lr * (it+1) / (warmup+1)
  int64_t iterations = 300000;          // iterations after the warm-up
  double lr = 2e-4;
  std::vector<int64_t> milestones = {200000};  // of the post-warm-up iterations
  double gamma = 0.05;
  double weight_decay = 0.0;
  double beta1 = 0.9, beta2 = 0.99;
  double commit = 0.02;                 // commitment loss weight
  double vel = 0.5;                     // velocity loss weight
  // Weight of the root trajectory loss (not in the official recipe: 0 there): the mean L1
  // distance, in metres, between the ground-plane root paths that recover_root integrates from
  // the reconstructed and from the input root dims (0: rotation velocity, 1-2: linear
  // velocity) over each window, both starting at the origin (root_trajectory). It weighs an
  // error in the first frames by every later frame it moves, as MPJPE with the trajectory does.
  double traj = 0.0;
  std::string recon = "l1_smooth";      // l1_smooth (beta 1), l1 or l2
  uint64_t seed = 123;
  // The parts to train (names, e.g. {"Root"}); empty: all. The others keep their weights and
  // codebooks (no gradient, no codebook update): a run that retrains one part of an existing
  // tokenizer (VQRunOptions::init), whose other parts then give the same codes as before.
  std::vector<std::string> parts;
  std::string init, init_hash;          // that tokenizer's file and hash (recorded, with parts)
  void validate() const;                // throws bipo::Error naming the bad field
  nlohmann::json to_json() const;
  static VQTrainOptions from_json(const nlohmann::json& j);
};

struct StepStats {
  int64_t iteration = 0;                // 1-based, warm-up included
  double lr = 0, loss = 0, recon = 0, commit = 0, vel = 0, traj = 0;  // traj: metres (unweighted)
  std::vector<double> perplexity;       // per part, of this batch (NaN: a part not trained)
  std::vector<int> codes_used;          // per part, distinct codes in this batch (-1: not trained)
};

struct ValStats {
  double feature_l1 = 0;  // mean |x - x_hat| of normalized features, mean over clips
  // Mean per-joint position error of the recovered joints (root trajectory included), mm, mean
  // over clips: the run's selection metric (best.tok).
  double mpjpe_mm = 0;
  // MoMask's MPJPE (motion::joint_errors aligned: each frame's root subtracted), mm, mean over
  // all poses: the number its evaluation and the literature's tokenizer tables report.
  double mpjpe_aligned_mm = 0;
  int64_t n_clips = 0;
  int64_t n_poses = 0;
};

// The root's ground-plane path of unnormalized features [B, T, D >= 3] (dims 0-2: rotation
// velocity, x/z linear velocity), as recover_root integrates it: [B, T, 2] (x, z) in metres,
// frame 0 at the origin. Differentiable (torch ops).
torch::Tensor root_trajectory(const torch::Tensor& features);

// Tokenize + detokenize each clip (unnormalized [T, D], cut to a multiple of the tokenizer's
// frames per token; shorter clips are skipped) in eval mode, and compare. No clip left: all 0.
ValStats validate_tokenizer(bipo::Tokenizer& tok, const std::vector<motion::FloatArray>& clips);

class VQTrainer {
 public:
  // Trains `tok` in place (its net must be freshly built or loaded; the trainer switches it
  // between train and eval mode). Throws bipo::Error when opt.parts names a part the
  // tokenizer does not have.
  VQTrainer(bipo::Tokenizer& tok, VQTrainOptions opt);
  // Per part: whether it is trained (opt.parts).
  const std::vector<bool>& trained_parts() const { return trained_; }

  int64_t iteration() const { return it_; }  // iterations done
  int64_t total_iterations() const;
  bool done() const { return it_ >= total_iterations(); }
  double lr_at(int64_t iteration) const;     // lr used by 1-based iteration `iteration`

  // Data-parallel: step() then takes the whole global batch, trains on this rank's equal slice
  // of it, averages the gradients over the ranks and gathers every rank's latents for the
  // codebook update (Quantizer::set_gather), so that every rank holds the weights and codebooks
  // of one process trained on the global batch. Rank 0's weights and EMA state are broadcast now.
  // Throws bipo::Error when the batch size is not a multiple of the ranks.
  void set_dist(std::shared_ptr<bipo::DistGroup> dist);
  // One iteration on normalized windows [B, T, D] (any device). Returns the batch statistics
  // (of the global batch in a distributed run).
  StepStats step(const torch::Tensor& batch);

  // validate_tokenizer() of the tokenizer under training.
  ValStats validate(const std::vector<motion::FloatArray>& clips);

  // The resume state: quantizer EMA, optimizer moments, generator and iteration (the weights
  // are in the tokenizer file). Written atomically.
  void save_state(const std::string& path) const;
  void load_state(const std::string& path);

  const VQTrainOptions& options() const { return opt_; }

 private:
  torch::Tensor recon_loss(const torch::Tensor& a, const torch::Tensor& b) const;
  bipo::Tokenizer& tok_;
  VQTrainOptions opt_;
  std::unique_ptr<torch::optim::AdamW> optim_;
  std::vector<torch::Tensor> vel_index_;  // per part [V_p] slots of the velocity dims
  std::vector<bool> trained_;             // per part
  // The trajectory loss: the part holding feature dims 0-2, their slots in it, mean and std.
  int traj_part_ = -1;
  torch::Tensor traj_slots_, traj_mean_, traj_std_;
  std::vector<torch::Tensor> params_;     // the trained parts' parameters, in net order
  torch::Generator gen_;
  int64_t it_ = 0;
  std::shared_ptr<bipo::DistGroup> dist_;
};

// A loss-curve plot (training loss and reconstruction, log scale, validation MPJPE on the
// right) written as PNG. Rows of `csv_rows`: iteration, loss, recon, val_mpjpe (NaN = none).
// `labels` names the three curves (the fourth column uses the right axis).
void write_loss_plot(const std::string& path, const std::vector<std::array<double, 4>>& rows,
                     const std::array<std::string, 3>& labels = {"loss", "recon", "val MPJPE (mm, right axis)"});

}  // namespace bipo_train

// Training our own T2M-style evaluator, for datasets without an official one (e.g. the synthetic
// set). The two stages of T2M (EricGuo5513/text-to-motion):
//   1. train_decomp_v3.py: a movement auto-encoder, MovementConvEncoder + MovementConvDecoder on
//      random windows, loss L1(recon, x) + lambda_sparsity mean|z| + lambda_smooth L1(z[1:], z[:-1]);
//   2. train_tex_mot_match.py: with the movement encoder frozen, the text and motion BiGRUs by
//      the contrastive loss (margin 10) on matched pairs and on pairs mismatched by a cyclic shift
//      of the batch, Adam 1e-4, gradient norm clipped to 0.5 per network.
// Word vectors are the user's GloVe files, or, by default, a table learned with the text encoder
// over the vocabulary of the training captions (stored in the evaluator file).
#pragma once

#include <torch/torch.h>

#include <functional>
#include <string>
#include <vector>

#include "bipo/dist.h"
#include "bipo/evaluation.h"
#include "bipo/evaluator.h"
#include "motion/data/normalize.h"

namespace bipo_train {

// MovementConvDecoder: [B, T/4, latent] -> [B, T, out]: ConvTranspose1d(k4, s2, p1) +
// LeakyReLU(0.2), twice (keys main.0, main.2), then Linear out_net (T2M's 'movement_dec').
class MovementConvDecoderImpl : public torch::nn::Module {
 public:
  MovementConvDecoderImpl(int64_t input_size, int64_t hidden_size, int64_t output_size);
  torch::Tensor forward(const torch::Tensor& inputs);

  torch::nn::Sequential main{nullptr};
  torch::nn::Linear out_net{nullptr};
};
TORCH_MODULE(MovementConvDecoder);

// T2M's init_weight: Xavier-normal weights and zero biases for every Linear, Conv1d and
// ConvTranspose1d (GRUs keep PyTorch's default init).
void init_t2m_weights(torch::nn::Module& m);

// The contrastive loss of Hadsell et al. as T2M writes it: mean over pairs of
// (1 - label) d^2 + label max(margin - d, 0)^2 with d = ||a - b|| (label 0: matched, 1: not).
torch::Tensor contrastive_loss(const torch::Tensor& a, const torch::Tensor& b,
                               const torch::Tensor& label, double margin);

struct EvaluatorTrainOptions {
  std::string data;                   // dataset folder (HumanML3D layout)
  std::string split = "train";
  std::string glove_dir;              // empty: learn word vectors from the training captions
  std::string glove_prefix = "our_vab";
  bipo::EvaluatorConfig sizes;        // dim_pose and (with GloVe) dim_word are set from the data
  bipo::EvalSetOptions set;           // loader settings of stage 2 (batch 32, as T2M)
  // Stage 1: movement auto-encoder.
  int64_t decomp_iters = 1000;
  int64_t decomp_batch = 128;
  int64_t window = 24;                // frames, a multiple of 4 (T2M HumanML3D: 24)
  double decomp_lr = 1e-4;
  double lambda_sparsity = 1e-3;
  double lambda_smooth = 1e-3;
  // Stage 2: text-motion matching.
  int64_t match_iters = 1000;
  double lr = 1e-4;
  double margin = 10.0;
  double clip_norm = 0.5;
  double dropout = 0.2;               // the movement encoder's (T2M: 0.2)
  uint64_t seed = 123;
  int64_t log_every = 50;
  std::function<void(const std::string&)> progress;
  void validate() const;  // throws bipo::Error naming the field
};

struct EvaluatorTrainResult {
  bipo::Evaluator evaluator{nullptr};
  torch::Tensor word_vectors;       // [V, dim_word] when learned, else undefined
  std::vector<std::string> vocab;   // V words when learned
  double last_rec_loss = 0.0;       // stage 1, mean over the last log_every iterations
  double last_match_loss = 0.0;     // stage 2, likewise
};

// Runs both stages on CPU. `norm` normalizes the features (the dataset's Mean/Std).
//
// With `dist` (bipo/dist.h), data-parallel and the same training as one process (up to dropout,
// which draws from a per-rank stream; dropout 0 makes it exact): every rank draws the same global
// batches from the one seeded stream and computes its rank_slice of the rows. Stage 1 sums the
// ranks' gradients weighted by their share of the rows; stage 2 all-gathers the text and motion
// embeddings, so the shifted negatives cross the ranks, and sums the gradients. Rank 0's initial
// weights are broadcast.
EvaluatorTrainResult train_evaluator(const EvaluatorTrainOptions& opt,
                                     const motion::Normalizer& norm, bipo::DistGroup* dist = nullptr);

}  // namespace bipo_train

// The T2M text-motion matching evaluator (Guo et al. 2022) that the BiPO protocol uses for every
// metric (spec bipo-model.md section 7.3): a movement conv encoder, a motion BiGRU and a text
// BiGRU over word vectors plus 15-way POS/VIP one-hots.
//
// Module and parameter names are those of the official checkpoint
// checkpoints/t2m/text_mot_match/model/finest.tar (keys movement_encoder, text_encoder,
// motion_encoder), so that official weights load one to one (docs/evaluator.md).
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "bipo/state_dict.h"
#include "motion/text/word_vectorizer.h"

namespace bipo {

// Sizes. Defaults are the official evaluator's (HumanML3D, Comp_v6_KLD005 opt.txt).
struct EvaluatorConfig {
  int64_t dim_pose = 263;                 // motion features; the last 4 (foot contacts) are dropped
  int64_t dim_word = 300;                 // GloVe
  int64_t dim_pos_ohot = 15;              // POS/VIP one-hot
  int64_t dim_text_hidden = 512;          // text GRU hidden size
  int64_t dim_coemb_hidden = 512;         // the shared embedding size
  int64_t dim_movement_enc_hidden = 512;  // conv hidden channels
  int64_t dim_movement_latent = 512;      // conv output channels
  int64_t dim_motion_hidden = 1024;       // motion GRU hidden size
  int64_t unit_length = 4;                // frames per movement token (two stride-2 convs)
  int64_t max_text_len = 20;              // words; +2 for sos/eos gives 22 slots
  int64_t max_motion_length = 196;        // frames

  // Throws bipo::Error naming the first bad field ("dim_pose must be > 4, got 3").
  void validate() const;
  // Sizes inferred from the shapes of a combined state_dict (keys prefixed movement_encoder.,
  // text_encoder., motion_encoder.). unit_length and the max lengths keep their defaults.
  static EvaluatorConfig from_state_dict(const StateDict& sd);
};

// MovementConvEncoder: [B, T, in] -> [B, T/4, out]. Conv1d(k4, s2, p1) + Dropout(0.2) +
// LeakyReLU(0.2), twice (keys main.0, main.3), then Linear out_net. The convolution runs over
// all T frames, padding included (the last token of a clip sees up to 3 frames past its end).
class MovementConvEncoderImpl : public torch::nn::Module {
 public:
  MovementConvEncoderImpl(int64_t input_size, int64_t hidden_size, int64_t output_size);
  torch::Tensor forward(const torch::Tensor& inputs);  // [B, T, input_size] -> [B, T/4, out]

  torch::nn::Sequential main{nullptr};
  torch::nn::Linear out_net{nullptr};
};
TORCH_MODULE(MovementConvEncoder);

// The shared BiGRU + head of both co-embedding encoders: input_emb Linear, bidirectional GRU
// from the learned initial state `hidden` [2, 1, H], final states [forward, backward] -> [B, 2H],
// then output_net = Linear(2H, H), LayerNorm(H), LeakyReLU(0.2), Linear(H, out).
class MotionEncoderBiGRUCoImpl : public torch::nn::Module {
 public:
  MotionEncoderBiGRUCoImpl(int64_t input_size, int64_t hidden_size, int64_t output_size);
  // inputs [B, T, input_size], lengths [B] int64 in tokens (1 <= len <= T), any order ->
  // [B, output_size] in input order.
  torch::Tensor forward(const torch::Tensor& inputs, const torch::Tensor& lengths);

  torch::nn::Linear input_emb{nullptr};
  torch::nn::GRU gru{nullptr};
  torch::nn::Sequential output_net{nullptr};
  torch::Tensor hidden;  // [2, 1, H]
};
TORCH_MODULE(MotionEncoderBiGRUCo);

// TextEncoderBiGRUCo: inputs = word_embs + pos_emb(pos_ohot) (Linear 15 -> 300), then the same
// BiGRU scheme as the motion encoder over the first sent_len slots.
class TextEncoderBiGRUCoImpl : public torch::nn::Module {
 public:
  TextEncoderBiGRUCoImpl(int64_t word_size, int64_t pos_size, int64_t hidden_size,
                         int64_t output_size);
  // word_embs [B, S, word], pos_ohot [B, S, pos], sent_lens [B] int64 (1 <= len <= S) ->
  // [B, output_size] in input order. The reference needs sent_lens sorted descending (its
  // loader's collate_fn sorts the batch); any order is accepted here, with the same result.
  torch::Tensor forward(const torch::Tensor& word_embs, const torch::Tensor& pos_ohot,
                        const torch::Tensor& sent_lens);

  torch::nn::Linear pos_emb{nullptr};
  torch::nn::Linear input_emb{nullptr};
  torch::nn::GRU gru{nullptr};
  torch::nn::Sequential output_net{nullptr};
  torch::Tensor hidden;  // [2, 1, H]
};
TORCH_MODULE(TextEncoderBiGRUCo);

// The three modules under the official names. Its state_dict keys are those of finest.tar with
// the module key as prefix ("motion_encoder.gru.weight_ih_l0").
class EvaluatorImpl : public torch::nn::Module {
 public:
  explicit EvaluatorImpl(const EvaluatorConfig& cfg = {});
  const EvaluatorConfig& config() const { return cfg_; }

  // EvaluatorModelWrapper.get_co_embeddings: motions [B, T, dim_pose] normalized and zero padded
  // (T a multiple of unit_length, 196 in the protocol), m_lens [B] frames (any order; m_lens /
  // unit_length >= 1 tokens). Returns [B, dim_coemb_hidden] in input order. No grad.
  torch::Tensor motion_embedding(const torch::Tensor& motions, const torch::Tensor& m_lens);
  // word_embs [B, 22, dim_word], pos_ohot [B, 22, dim_pos_ohot], sent_lens [B] -> [B, coemb].
  torch::Tensor text_embedding(const torch::Tensor& word_embs, const torch::Tensor& pos_ohot,
                               const torch::Tensor& sent_lens);
  // Both, as get_co_embeddings returns them: {text, motion}.
  std::pair<torch::Tensor, torch::Tensor> co_embeddings(const torch::Tensor& word_embs,
                                                        const torch::Tensor& pos_ohot,
                                                        const torch::Tensor& sent_lens,
                                                        const torch::Tensor& motions,
                                                        const torch::Tensor& m_lens);

  MovementConvEncoder movement_encoder{nullptr};
  TextEncoderBiGRUCo text_encoder{nullptr};
  MotionEncoderBiGRUCo motion_encoder{nullptr};

 private:
  EvaluatorConfig cfg_;
};
TORCH_MODULE(Evaluator);

// Reads evaluator weights as one combined StateDict (prefixed keys): a .safetensors file with
// prefixed keys (our format; see save_evaluator), or a torch.save() file laid out as the official
// finest.tar ({'movement_encoder': sd, 'text_encoder': sd, 'motion_encoder': sd, ...}; other
// keys such as optimizer states are ignored). Throws bipo::Error naming the file.
StateDict read_evaluator_weights(const std::string& path);
// Builds an evaluator sized from the weights, loads them, and puts it in eval mode. A stored
// "word_vectors" tensor (see save_evaluator) is not part of the modules and is skipped here.
Evaluator load_evaluator(const std::string& path);
// Writes the weights as safetensors with the sizes as metadata (format "bipo-evaluator",
// version "1"). An evaluator trained with learned word vectors (motion-train-eval without
// GloVe) stores them too: tensor "word_vectors" [V, dim_word] and metadata "vocab" (the V words
// joined by '\n').
void save_evaluator(const std::string& path, Evaluator& evaluator,
                    const torch::Tensor& word_vectors = {},
                    const std::vector<std::string>& vocab = {});
// The learned word vectors stored in an evaluator .safetensors file, or nullopt when it has none
// (the official evaluator needs the user's GloVe files). Throws on an unsupported version.
std::optional<motion::WordVectors> read_evaluator_word_vectors(const std::string& path);

}  // namespace bipo

// CLIP's text tower (openai/CLIP clip/model.py: CLIP.encode_text), two ways:
//   * ClipTextTower: our LibTorch module. Parameter names are CLIP's state_dict keys
//     (token_embedding.weight, positional_embedding, transformer.resblocks.{i}.{ln_1, attn.
//     in_proj_weight, attn.in_proj_bias, attn.out_proj, ln_2, mlp.c_fc, mlp.c_proj},
//     ln_final, text_projection), so a text-tower or whole-CLIP state_dict loads one to one.
//   * ClipScriptedText: OpenAI's released TorchScript archive (ViT-B-32.pt) through
//     torch::jit::load, calling its own `encode_text`.
// Both map [B, context] int64 token ids (SOT ... EOT, zero padded) to [B, embed_dim] features,
// the row at argmax(ids) (the first EOT) times text_projection, without L2 normalization.
// Precision follows clip.load: on CUDA the Linear / attention / projection weights are fp16
// (convert_weights), LayerNorm computes in fp32 and casts back; on CPU everything is fp32.
#pragma once

#include <torch/script.h>
#include <torch/torch.h>

#include <string>

#include "bipo/state_dict.h"

namespace bipo {

struct ClipTextConfig {
  int64_t width = 512;  // transformer width
  int64_t layers = 12;
  int64_t heads = 8;
  int64_t vocab_size = 49408;
  int64_t context_length = 77;
  int64_t embed_dim = 512;  // text_projection columns

  // Throws bipo::Error quoting the bad field (all positive, width divisible by heads).
  void validate() const;
  // As clip.model.build_model: embed_dim = text_projection.shape[1], context_length =
  // positional_embedding.shape[0], vocab_size = token_embedding.weight.shape[0], width =
  // ln_final.weight.shape[0], heads = width / 64, layers = the number of distinct
  // transformer.resblocks.{i}. Throws bipo::Error naming a missing key.
  static ClipTextConfig from_state_dict(const StateDict& sd);
};

// nn.MultiheadAttention as CLIP uses it (packed q/k/v projection, additive mask).
class ClipAttentionImpl : public torch::nn::Module {
 public:
  ClipAttentionImpl(int64_t width, int64_t heads);
  // x: [B, L, W], mask: [L, L] additive (same dtype as x) -> [B, L, W]
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& mask);

  torch::Tensor in_proj_weight;  // [3W, W]; rows [0, W) q, [W, 2W) k, [2W, 3W) v
  torch::Tensor in_proj_bias;    // [3W]
  torch::nn::Linear out_proj{nullptr};

 private:
  int64_t width_, heads_;
};
TORCH_MODULE(ClipAttention);

class ClipMlpImpl : public torch::nn::Module {
 public:
  explicit ClipMlpImpl(int64_t width);
  torch::Tensor forward(const torch::Tensor& x);  // c_proj(QuickGELU(c_fc(x)))
  torch::nn::Linear c_fc{nullptr}, c_proj{nullptr};
};
TORCH_MODULE(ClipMlp);

class ClipResidualBlockImpl : public torch::nn::Module {
 public:
  ClipResidualBlockImpl(int64_t width, int64_t heads);
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& mask);  // [B, L, W]
  torch::nn::LayerNorm ln_1{nullptr}, ln_2{nullptr};
  ClipAttention attn{nullptr};
  ClipMlp mlp{nullptr};
};
TORCH_MODULE(ClipResidualBlock);

class ClipTransformerImpl : public torch::nn::Module {
 public:
  ClipTransformerImpl(int64_t width, int64_t layers, int64_t heads);
  torch::nn::ModuleList resblocks{nullptr};
};
TORCH_MODULE(ClipTransformer);

class ClipTextTowerImpl : public torch::nn::Module {
 public:
  explicit ClipTextTowerImpl(const ClipTextConfig& config);

  // tokens: [B, context_length] int64 -> [B, embed_dim] in the weights' compute dtype.
  // Throws bipo::Error on a wrong shape or an id outside [0, vocab_size).
  torch::Tensor forward(const torch::Tensor& tokens);
  // Same, and appends [B, L, W] float32 copies of: the embeddings, each block's output and the
  // ln_final output (layers + 2 tensors) to `intermediates` when it is not null.
  torch::Tensor encode(const torch::Tensor& tokens, std::vector<torch::Tensor>* intermediates);
  // clip.model.convert_weights: Linear, attention and text_projection weights to fp16;
  // LayerNorm and embedding tables stay fp32 (embeddings are cast to fp16 when looked up).
  void convert_to_half();
  torch::ScalarType compute_dtype() const;
  const ClipTextConfig& config() const { return config_; }

  torch::nn::Embedding token_embedding{nullptr};
  torch::Tensor positional_embedding;  // [context_length, W]
  ClipTransformer transformer{nullptr};
  torch::nn::LayerNorm ln_final{nullptr};
  torch::Tensor text_projection;  // [W, embed_dim], applied as x @ text_projection

 private:
  ClipTextConfig config_;
  torch::Tensor mask_;  // [L, L] float32, -inf above the diagonal
};
TORCH_MODULE(ClipTextTower);

// Keeps only the text-tower keys of a text-tower or whole-CLIP state_dict (drops visual.*,
// logit_scale and the 0-d input_resolution / context_length / vocab_size entries).
StateDict clip_text_keys(const StateDict& sd);
// Reads a state_dict (.safetensors or a torch zip), infers the config, loads it strictly, moves it
// to `device` and converts to fp16 there when `device` is CUDA. Errors name the file.
ClipTextTower load_clip_text_tower(const std::string& path, const torch::Device& device);

// OpenAI's TorchScript CLIP (or any archive with an `encode_text(Tensor) -> Tensor` method).
class ClipScriptedText {
 public:
  // Loads onto `device`, re-points the graph's device constants to it (as clip.load does) and,
  // on CPU, turns its fp16 casts into fp32 and the weights to fp32. Throws bipo::Error naming the
  // file when it cannot be read or has no encode_text.
  ClipScriptedText(const std::string& path, const torch::Device& device);
  // tokens: [B, L] int64 (any device) -> [B, E] float32 on CPU.
  torch::Tensor encode_tokens(const torch::Tensor& tokens);
  // token_embedding.weight rows, or -1 when the archive does not name that parameter.
  int64_t vocab_size() const { return vocab_size_; }
  const torch::Device& device() const { return device_; }

 private:
  torch::jit::Module module_;
  torch::Device device_;
  int64_t vocab_size_ = -1;
  std::string path_;
};

}  // namespace bipo

// The six part VQ-VAEs of BiPO/ParCo (`HumanVQVAEBodyPart`, spec section 2): per part a 1-d conv
// encoder with dilated ResNet blocks, an EMA-reset quantizer and a mirrored decoder.
//
// Module names equal the official state_dict keys ("vqvae.enc_Root.model.0.weight", ...,
// "vqvae.quantizer_L_Arm.codebook"), so an official `{'net': state_dict}` loads one to one
// with bipo::load_into(). Widths, depth, codebook size and down-sampling are configuration.
#pragma once

#include <torch/torch.h>

#include "bipo/model_config.h"

#include <functional>

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace bipo {

// pre-activation residual block: x + conv2(relu(conv1(relu(x)))), conv1 dilated k3.
class ResConv1DBlockImpl : public torch::nn::Module {
 public:
  ResConv1DBlockImpl(int width, int dilation);
  torch::Tensor forward(const torch::Tensor& x);  // [B, W, T] -> [B, W, T]

 private:
  torch::nn::Conv1d conv1_{nullptr}, conv2_{nullptr};
};
TORCH_MODULE(ResConv1DBlock);

// `depth` blocks with dilations g^(depth-1) ... g^0 (the official reversed order: 9, 3, 1).
class Resnet1DImpl : public torch::nn::Module {
 public:
  Resnet1DImpl(int width, int depth, int growth);
  torch::Tensor forward(const torch::Tensor& x) { return model_->forward(x); }

 private:
  torch::nn::Sequential model_{nullptr};
};
TORCH_MODULE(Resnet1D);

class EncoderImpl : public torch::nn::Module {
 public:
  EncoderImpl(const PartVQConfig& part, const VQConfig& cfg);
  torch::Tensor forward(const torch::Tensor& x) { return model_->forward(x); }  // [B, D, T] -> [B, C, T/4]

 private:
  torch::nn::Sequential model_{nullptr};
};
TORCH_MODULE(Encoder);

class DecoderImpl : public torch::nn::Module {
 public:
  DecoderImpl(const PartVQConfig& part, const VQConfig& cfg);
  torch::Tensor forward(const torch::Tensor& x) { return model_->forward(x); }  // [B, C, L] -> [B, D, 4L]

 private:
  torch::nn::Sequential model_{nullptr};
};
TORCH_MODULE(Decoder);

// QuantizeEMAReset. The state_dict holds only `codebook` [K, C]; the EMA accumulators
// (code_sum [K, C], code_count [K]) are training state, kept outside the state_dict so official
// checkpoints load, and exported/imported with ema_state()/set_ema_state() for exact resume.
class QuantizerImpl : public torch::nn::Module {
 public:
  QuantizerImpl(int n_codes, int code_dim, double mu);

  // x: [N, C] -> indices [N] int64: argmin_k |x|^2 - 2 x.E_k + |E_k|^2, first index on ties.
  torch::Tensor quantize(const torch::Tensor& x) const;
  torch::Tensor dequantize(const torch::Tensor& idx) const;  // [...] -> [..., C]

  struct Output {
    torch::Tensor quantized;   // [B, C, L], straight-through x + sg(x_q - x)
    torch::Tensor commit;      // scalar MSE(x, sg(x_q))
    torch::Tensor perplexity;  // scalar, of this batch's code use
    torch::Tensor indices;     // [B*L]
  };
  // x: [B, C, L]. In training mode: first call initializes the codebook from the batch, then the
  // EMA update and dead-code reset run (after quantizing with the old codebook), as the
  // official forward does. `rng` draws the tiling noise (used only when B*L < K).
  Output forward(const torch::Tensor& x, torch::Generator* rng = nullptr);

  // The official init_codebook / update_codebook, exposed for tests. x: [N, C].
  void init_codebook(const torch::Tensor& x, torch::Generator* rng = nullptr);
  torch::Tensor update_codebook(const torch::Tensor& x, const torch::Tensor& idx,
                                torch::Generator* rng = nullptr);  // returns perplexity

  // Data-parallel training: `gather` maps this rank's latents [N, C] to every rank's, in rank
  // order, so that the codebook initialization, the EMA statistics and the dead-code reset see
  // the global batch and every rank keeps the same codebook. Empty = this process's batch.
  void set_gather(std::function<torch::Tensor(const torch::Tensor&)> gather) { gather_ = std::move(gather); }
  bool initialized() const { return initialized_; }
  const torch::Tensor& codebook() const { return codebook_; }
  // {"code_sum", "code_count", "initialized"} (empty tensors when not initialized).
  std::vector<std::pair<std::string, torch::Tensor>> ema_state() const;
  void set_ema_state(const std::vector<std::pair<std::string, torch::Tensor>>& s);
  int n_codes() const { return n_codes_; }
  int code_dim() const { return code_dim_; }

 private:
  torch::Tensor tile(const torch::Tensor& x, torch::Generator* rng) const;
  std::function<torch::Tensor(const torch::Tensor&)> gather_;
  int n_codes_, code_dim_;
  double mu_;
  torch::Tensor codebook_;
  torch::Tensor code_sum_, code_count_;
  bool initialized_ = false;
};
TORCH_MODULE(Quantizer);

// The six part VQ-VAEs (official VQVAE_bodypart, registered as "vqvae" by PartVQVAE below).
class VQVAEBodyPartImpl : public torch::nn::Module {
 public:
  explicit VQVAEBodyPartImpl(const VQConfig& cfg);
  std::vector<Encoder> enc;
  std::vector<Decoder> dec;
  std::vector<Quantizer> quant;
};
TORCH_MODULE(VQVAEBodyPart);

// HumanVQVAEBodyPart: holds the parts under "vqvae." like the official checkpoint.
class PartVQVAEImpl : public torch::nn::Module {
 public:
  explicit PartVQVAEImpl(VQConfig cfg);
  const VQConfig& config() const { return cfg_; }

  // parts[p]: [B, T, D_p] (normalized), T a multiple of frames_per_token().
  // Returns per part the encoder output [B, C_p, T/4] (channels first, before quantization).
  std::vector<torch::Tensor> encode_latent(const std::vector<torch::Tensor>& parts);
  // Per part code indices [B, T/4] int64.
  std::vector<torch::Tensor> encode(const std::vector<torch::Tensor>& parts);
  // indices[p]: [B, L] int64 in 0..K-1, the same L for every part -> parts [B, 4L, D_p].
  std::vector<torch::Tensor> decode(const std::vector<torch::Tensor>& indices);

  struct TrainOutput {
    std::vector<torch::Tensor> recon;       // [B, T, D_p]
    std::vector<torch::Tensor> commit;      // scalars
    std::vector<torch::Tensor> perplexity;  // scalars
    std::vector<torch::Tensor> indices;     // [B*L]
  };
  // The official forward (straight-through quantizer; EMA update in training mode).
  // `only` (size n_parts, or empty for all): the parts to run; the others are not touched (no
  // EMA update, no random draw) and their outputs are undefined tensors.
  TrainOutput forward(const std::vector<torch::Tensor>& parts, torch::Generator* rng = nullptr,
                      const std::vector<bool>& only = {});

  VQVAEBodyPart vqvae{nullptr};

 private:
  void check_parts(const std::vector<torch::Tensor>& parts, const char* what) const;
  VQConfig cfg_;
};
TORCH_MODULE(PartVQVAE);

}  // namespace bipo

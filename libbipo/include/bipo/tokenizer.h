// The motion tokenizer: six part VQ-VAEs plus the normalization statistics they were trained
// with, stored as one versioned file and identified by a content hash.
//
// File format (version 1): a safetensors file whose tensors are the model state (official key
// names, "vqvae.enc_Root.model.0.weight", ...) plus "norm.mean" and "norm.std" [D], and whose
// __metadata__ holds
//   "format":  "bipo-tokenizer"
//   "version": "1"
//   "config":  JSON {"vq": VQConfig::to_json(), "feature_dim": 263, "layout": "t2m", "fps": 20}
//   "train":   JSON of the training hyper-parameters and results (informational, may be "{}")
//   "hash":    16 hex digits, FNV-1a 64 over the config string and every tensor (name, dtype,
//              shape, bytes) in key order. Token records carry it in meta["tokenizer"].
// Loaders reject other versions with "Unsupported tokenizer version N." and verify the hash.
#pragma once

#include <torch/torch.h>

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "bipo/vqvae.h"
#include "motion/core/array.h"
#include "motion/data/normalize.h"
#include "motion/core/record.h"

namespace bipo {

constexpr int kTokenizerVersion = 1;
constexpr const char* kTokenizerFormat = "bipo-tokenizer";

class Tokenizer {
 public:
  // A fresh (randomly initialized) tokenizer. `norm` must have the feature dim of the part
  // layout (263). Throws bipo::Error on a bad config or statistics.
  Tokenizer(VQConfig cfg, motion::Normalizer norm, torch::Device device = torch::kCPU);

  // Reads our format. Errors name the file: "'x.tok': Unsupported tokenizer version 2.".
  static Tokenizer load(const std::string& path, torch::Device device = torch::kCPU);
  // Official weights (a torch.save {'net': state_dict} .pth, or a safetensors export of it)
  // with the architecture `cfg` and the statistics the model was trained with.
  static Tokenizer from_official(const std::string& weights, const VQConfig& cfg,
                                 motion::Normalizer norm, torch::Device device = torch::kCPU);
  // Writes atomically (safetensors). Recomputes and returns the hash.
  std::string save(const std::string& path) const;

  const std::string& hash() const { return hash_; }
  // Recomputes the hash from the current weights (after training steps).
  const std::string& update_hash();
  const VQConfig& config() const { return cfg_; }
  const motion::Normalizer& normalizer() const { return norm_; }
  torch::Device device() const { return device_; }
  int frames_per_token() const { return cfg_.frames_per_token(); }
  nlohmann::json& train_info() { return train_info_; }
  const nlohmann::json& train_info() const { return train_info_; }
  PartVQVAE& net() { return net_; }

  // features: unnormalized [T, D], T >= frames_per_token(). Returns tokens [n_parts, T / 4]
  // int32 (trailing T % 4 frames are not encoded). Throws bipo::Error on a bad shape/value.
  motion::Array<int32_t> tokenize(const motion::FloatArray& features) const;
  // tokens: [n_parts, L] int32, L >= 1, each in 0..n_codes-1. Returns unnormalized features
  // [4 L, D]: parts decoded, merged (shared joint 9 averaged) and denormalized.
  motion::FloatArray detokenize(const motion::Array<int32_t>& tokens) const;

  // Batched forms: one forward per group of equal-length clips (at most `max_batch` each).
  // Results equal the one-clip forms up to float rounding (kernels depend on the batch size).
  std::vector<motion::Array<int32_t>> tokenize(const std::vector<motion::FloatArray>& clips,
                                               int max_batch = 64) const;
  std::vector<motion::FloatArray> detokenize(const std::vector<motion::Array<int32_t>>& tokens,
                                             int max_batch = 64) const;

  // Normalized features [B, T, D] -> parts [B, T, D_p] on the model's device, and back
  // (parts merged with the layout's shared-index average). Used by training and the apps.
  std::vector<torch::Tensor> split(const torch::Tensor& feats) const;
  torch::Tensor merge(const std::vector<torch::Tensor>& parts) const;
  torch::Tensor normalize(const torch::Tensor& feats) const;    // (x - mean) / std
  torch::Tensor denormalize(const torch::Tensor& feats) const;  // x * std + mean

  // A token record for `source` (name, fps, captions and meta are kept): payload [n_parts, L],
  // meta "tokenizer" = hash(), "n_frames" = the feature length that was tokenized (n_frames < 0:
  // the source payload's first dim).
  motion::Record token_record(const motion::Record& source, const motion::Array<int32_t>& tokens,
                              int64_t n_frames = -1) const;
  // Throws bipo::Error("<what>: ...") unless `r` is a token record made by this tokenizer with
  // [n_parts, L >= 1] tokens.
  void check_token_record(const motion::Record& r, const std::string& what) const;

 private:
  std::string compute_hash() const;
  std::string config_string() const;
  VQConfig cfg_;
  motion::Normalizer norm_;
  torch::Device device_;
  mutable PartVQVAE net_{nullptr};
  torch::Tensor mean_, std_;                // [D] on device
  std::vector<torch::Tensor> part_index_;   // per part [D_p] int64 feature indices, on device
  torch::Tensor shared_index_;              // [S] feature indices held by several parts
  std::vector<std::vector<std::pair<int, int64_t>>> shared_sources_;  // per shared index: (part, slot) in sum order
  nlohmann::json train_info_ = nlohmann::json::object();
  std::string hash_;
};

// FNV-1a 64 of bytes, for content hashes.
uint64_t fnv1a64(const void* data, size_t size, uint64_t h = 0xcbf29ce484222325ULL);

}  // namespace bipo

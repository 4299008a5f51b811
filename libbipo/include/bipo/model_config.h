// The configurations of BiPO's models, without LibTorch: the six part VQ-VAEs (VQConfig) and
// the transformer (TransformerConfig), their JSON forms (ours and the official/parity ones), the
// part names and the token ids. Tokenizer and model files carry these JSON forms in their
// safetensors metadata; the fuzz build links this file (fuzz_model_config) without torch.
#pragma once

#include <array>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace bipo {

constexpr int kNumParts = 6;
constexpr int64_t kNumCodes = 512;  // per part codebook; the ids below are literals in the official code
constexpr int64_t kEndId = 512;     // END: also the 513th output class
constexpr int64_t kPadId = 513;     // PAD: input only
constexpr int64_t kMaskId = 514;    // MASK: input only
constexpr int64_t kNumInputIds = 515;
constexpr int64_t kNumClasses = 513;

// Part names in the fixed order of the official code.
const std::array<std::string, kNumParts>& part_names();
// Index of a part by its official name ("L_Arm" -> 5); throws bipo::Error listing the names.
int part_index(const std::string& name);

struct PartVQConfig {
  std::string name;    // "Root", "R_Leg", ...
  int input_dim = 0;   // D_p: 7, 50, 50, 60, 60, 60 for HumanML3D
  int width = 0;       // conv width W (official parts_hidden_dim)
  int code_dim = 0;    // C: encoder output = code vector size (parts_code_dim == parts_output_dim)
  int n_codes = 512;   // codebook rows K
};

struct VQConfig {
  std::vector<PartVQConfig> parts;  // in part order
  int down_t = 2;                   // number of stride-2 down-sampling stages (T / 2^down_t codes)
  int stride_t = 2;                 // must be 2: the official decoder always up-samples by 2
  int depth = 3;                    // ResNet blocks per stage
  int dilation_growth_rate = 3;     // block dilations g^(depth-1), ..., g, 1
  double mu = 0.99;                 // quantizer EMA decay

  // The released BiPO configuration: widths/codes 64 (Root) and 128, 512 codes, down-sampling 4.
  static VQConfig paper();
  // Every part the same width and code dim (Root: root_width) — for tests and small models.
  static VQConfig uniform(int root_width, int width, int n_codes = 512);
  // Throws bipo::Error naming the first bad field and its value.
  void validate() const;
  int frames_per_token() const { return 1 << down_t; }  // 4
  int n_parts() const { return static_cast<int>(parts.size()); }
  int total_input_dim() const;  // 287 for HumanML3D (joint 9 three times)
  // The encoder's receptive field in input frames: how many consecutive frames one code depends
  // on (176 for the paper's configuration). Frames farther than this from a code do not change it.
  int receptive_field() const;

  // Our JSON form: {"parts": [{"name", "input_dim", "width", "code_dim", "n_codes"}...],
  // "down_t", "stride_t", "depth", "dilation_growth_rate", "mu"}.
  nlohmann::json to_json() const;
  // Reads our JSON form, or the official/parity form ({"parts_input_dim": {...},
  // "parts_hidden_dim": {...}, "parts_code_dim": {...}, "parts_code_nb": {...}, ...}).
  // Throws bipo::Error naming the missing or bad field; the result is validated.
  static VQConfig from_json(const nlohmann::json& j);
};

// Sizes of the transformer. Every part uses the same embed_dim (the official configurations do).
struct TransformerConfig {
  int64_t clip_dim = 512;
  int64_t block_size = 51;     // AR sequence length: condition + (block_size - 1) tokens
  int64_t num_layers = 14;
  int64_t n_head = 16;
  int64_t embed_dim = 256;     // per part
  int64_t fc_rate = 4;         // block MLP hidden = fc_rate * embed_dim
  int64_t num_mlp_layers = 3;  // fuse MLP: Linear+GELU pairs
  double dropout = 0.1;        // attention, residual and block-MLP dropout (training only)
  double alpha = 1.0;          // weight of the fused information
  bool use_fuse = true;

  int64_t max_tokens() const { return block_size - 1; }  // 50
  int64_t fuse_in() const { return (kNumParts - 1) * embed_dim; }
  int64_t fuse_hidden() const { return (fuse_in() + embed_dim) / 2; }

  // Throws bipo::Error naming the field and its value: sizes must be positive, embed_dim a
  // multiple of 8 and of n_head, block_size odd and >= 3 (so that refinement covers every
  // even position), num_mlp_layers >= 2, dropout in [0, 1).
  void validate() const;
  // The official constructor arguments as JSON (keys of the parity config.json: clip_dim,
  // block_size, num_layers, n_head, drop_out_rate, fc_rate, use_fuse, fuse_ver, alpha,
  // num_mlp_layers, parts_embed_dim, parts_code_nb). Rejects per-part sizes that differ.
  static TransformerConfig from_json(const std::string& json);
  std::string to_json() const;
  // The paper's configuration: 6 x 256, 14 layers, 16 heads (166M parameters).
  static TransformerConfig paper() { return {}; }
};

}  // namespace bipo

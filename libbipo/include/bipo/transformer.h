// The BiPO text-to-motion transformer (`TransformerFuseHiddenDim`, fuse V1_3, of the official
// seoneun/BiPO code): six part streams (Root, R_Leg, L_Leg, Backbone, R_Arm, L_Arm) with
// pre-LN GPT blocks, exchanging information from layer 1 on through the Selective Part
// Coordination MLPs, in uni-directional (causal) or bidirectional (hybrid mask) mode.
// Spec: shared/reference/bipo-model.md §3. Module names equal the official state_dict keys.
#pragma once

#include <torch/torch.h>

#include "bipo/model_config.h"

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

namespace bipo {

// "[2, 6, 50]": a tensor's shape for error messages.
std::string shape_of(const torch::Tensor& t);

// Visibility masks, true = key j may be attended by query i (§3.5).
// Causal: [T, T], j <= i.
torch::Tensor causal_visibility(int64_t T);
// Hybrid (BAMM) mask of the bidirectional mode: a [B, T] (bool or 0/1 ints, 1 = visible) ->
// [B, T, T] with j visible to i iff a_j or (!a_i and j <= i).
torch::Tensor hybrid_visibility(const torch::Tensor& a);
// Per-part sequence visibility of the bidirectional mode at inference: ids [B, t] ->
// [B, t + 2] bool: the condition slot and the appended slot are visible, MASK ids are not.
torch::Tensor bidirectional_sequence_visibility(const torch::Tensor& ids);
// The id appended in bidirectional mode: PAD if the last id is END or PAD, else END. [B, t] -> [B].
torch::Tensor appended_ids(const torch::Tensor& ids);

struct PositionEmbeddingImpl : torch::nn::Module {
  PositionEmbeddingImpl(int64_t length, int64_t dim);
  torch::Tensor embed;  // [length, 1, dim], fixed sinusoids (a non-trainable parameter)
};
TORCH_MODULE(PositionEmbedding);

struct CausalCrossConditionalSelfAttentionImpl : torch::nn::Module {
  CausalCrossConditionalSelfAttentionImpl(int64_t embed_dim, int64_t block_size, int64_t n_head,
                                          double dropout);
  // x [B, T, C]; additive_mask [B or 1, 1, T, T] (0 or -inf) -> [B, T, C]
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& additive_mask);
  // The output row `row` alone: keys and values from every row of x, the query from that row.
  // -> [B, 1, C], the same values as forward(x, mask).narrow(1, row, 1) up to float rounding.
  torch::Tensor forward_row(const torch::Tensor& x, const torch::Tensor& additive_mask, int64_t row);
  // One new position with a KV cache: x [B, 1, C]; caches [B, H, T_max, C/H], rows < pos
  // already filled; writes row pos and attends rows 0..pos. -> [B, 1, C]
  torch::Tensor forward_step(const torch::Tensor& x, torch::Tensor& k_cache, torch::Tensor& v_cache,
                             int64_t pos);

  torch::nn::Linear key{nullptr}, query{nullptr}, value{nullptr}, proj{nullptr};
  torch::nn::Dropout attn_drop{nullptr}, resid_drop{nullptr};
  torch::Tensor mask, mask_;  // buffers [1, 1, 51, 51] and [1, 1, 52, 52] (lower triangles)
  int64_t n_head;
};
TORCH_MODULE(CausalCrossConditionalSelfAttention);

struct BlockImpl : torch::nn::Module {
  BlockImpl(int64_t embed_dim, int64_t block_size, int64_t n_head, double dropout, int64_t fc_rate);
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& additive_mask);
  // Output row `row` alone: [B, 1, C].
  torch::Tensor forward_row(const torch::Tensor& x, const torch::Tensor& additive_mask, int64_t row);
  torch::Tensor forward_step(const torch::Tensor& x, torch::Tensor& k_cache, torch::Tensor& v_cache,
                             int64_t pos);

  torch::nn::LayerNorm ln1{nullptr}, ln2{nullptr};
  CausalCrossConditionalSelfAttention attn{nullptr};
  torch::nn::Sequential mlp{nullptr};  // 0 Linear, 1 GELU, 2 Linear, 3 Dropout
};
TORCH_MODULE(Block);

// FuseModuleV1_3: x + alpha * MLP(y), the MLP ending in GELU (its dropout branch is unreachable).
struct FuseModuleImpl : torch::nn::Module {
  FuseModuleImpl(int64_t in_features, int64_t out_features, int64_t num_mlp_layers, double alpha);
  // x [B, T, C], y [B, T, 5C] (the other parts, in part order) -> [B, T, C]
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& y);

  torch::nn::Sequential mlp{nullptr};
  double alpha;
};
TORCH_MODULE(FuseModule);

// Options of one forward pass.
struct ForwardOptions {
  // Partial Occlusion (§3.6): for every layer >= 1, receiving part and source part, the source's
  // LN'd features are zeroed in the receiver's fuse input with this probability (one draw each,
  // shared by the whole batch and every position). 0 = off (no draws).
  double occlusion_prob = 0.0;
  std::optional<torch::Generator> generator;  // for the occlusion draws; default generator if empty
  // Bidirectional mode only: compute the head only at this sequence position (>= 0), giving
  // logits [B, 1, 513]. -1 = every position.
  int64_t only_position = -1;
};

struct StepWorkspace;  // transformer_step.cpp
struct BiWorkspace;

// Keys and values of the AR phase, for every part and layer.
struct KvCache {
  std::vector<torch::Tensor> k, v;  // [num_layers * 6] each [B, H, block_size, C/H]
  int64_t length = 0;               // positions filled
  int64_t batch = 0;
  // The buffers of the raw step (no allocation per step) and the model's weight pointers, taken
  // when the cache was made: the cache belongs to one model whose weights do not change while
  // it is used. Null: the torch path.
  std::shared_ptr<StepWorkspace> work;
};

struct BipoTransformerImpl : torch::nn::Module {
  explicit BipoTransformerImpl(const TransformerConfig& config);

  // Uni-directional (AR) mode. ids [B, 6, t] int64 with 0 <= t <= block_size - 1 (t = 0: the
  // condition slot only); clip [B, clip_dim] -> 6 logits [B, t + 1, 513].
  std::vector<torch::Tensor> forward_ar(const torch::Tensor& ids, const torch::Tensor& clip,
                                        const ForwardOptions& opt = {});
  // Bidirectional mode. ids [B, 6, t], 1 <= t <= block_size - 1. `visible` [B, 6, t] (bool)
  // marks the token positions visible in the hybrid mask; undefined = ids != MASK (inference).
  // Training passes its own (pkeep MASKs stay visible). -> 6 logits [B, t + 2, 513].
  std::vector<torch::Tensor> forward_bi(const torch::Tensor& ids, const torch::Tensor& clip,
                                        const torch::Tensor& visible = {},
                                        const ForwardOptions& opt = {});

  // KV-cached AR step (inference, no occlusion, no grad): appends sequence position
  // cache.length (0 = the condition, n + 1 = the embedding of `last_ids`, the token at n) and
  // returns 6 logits [B, 513] predicting token cache.length - 1 after the call.
  // last_ids [B, 6] int64 (ignored at position 0). cond [B, 6, C] from condition_embeddings().
  // raw (the default): steps without autograd run on raw buffers with one BLAS call per Linear
  // (transformer_step.cpp), within float rounding of the torch path that raw = false keeps.
  KvCache make_cache(int64_t batch, bool raw = true) const;
  std::vector<torch::Tensor> step(KvCache& cache, const torch::Tensor& cond,
                                  const torch::Tensor& last_ids);
  // Per-part condition embeddings: clip [B, clip_dim] -> [B, 6, C].
  torch::Tensor condition_embeddings(const torch::Tensor& clip);

  const TransformerConfig& config() const { return config_; }

  // Inference bidirectional passes (no autograd, no occlusion) on raw buffers with one BLAS call
  // per Linear (transformer_step.cpp), within float rounding of the torch modules' forward,
  // which false selects.
  bool raw_inference = true;

  // Per part p (official names "<part>_tok_emb", ...).
  std::vector<torch::nn::Embedding> tok_emb;
  std::vector<torch::nn::Linear> cond_emb;
  std::vector<PositionEmbedding> pos_embed_1, pos_embed_2;
  std::vector<std::vector<Block>> blocks;             // [part][layer]
  std::vector<std::vector<torch::nn::LayerNorm>> ln;  // [part][layer]; layer 0 empty
  std::vector<std::vector<FuseModule>> fuse;          // [part][layer]; layer 0 empty
  std::vector<torch::nn::LayerNorm> ln_f;
  std::vector<torch::nn::Linear> head;

 private:
  void check_inputs(const torch::Tensor& ids, const torch::Tensor& clip, bool bi) const;
  // h: 6 x [B, T, C] embedded sequences; masks: 6 additive masks. Runs every layer in place.
  // last_row >= 0: the last layer computes that sequence row alone, leaving h[p] [B, 1, C].
  void run_layers(std::vector<torch::Tensor>& h, const std::vector<torch::Tensor>& masks,
                  const ForwardOptions& opt, int64_t last_row = -1);
  std::vector<bool> draw_occlusion(const ForwardOptions& opt);
  std::shared_ptr<StepWorkspace> make_step_workspace(int64_t batch) const;  // null if unusable
  bool collect_weights(StepWorkspace& w) const;
  // The raw path applies: no autograd, float CPU contiguous weights, the BLAS found.
  bool raw_usable() const;
  // The layers and head of an inference bidirectional pass on raw buffers (one BLAS call per
  // Linear and per attention head): h 6 x [B, T2, C] embedded, masks 6 additive [B, 1, T2, T2]
  // -> 6 logits [B, 1 or T2, 513].
  std::vector<torch::Tensor> raw_bi_layers(const std::vector<torch::Tensor>& h, const std::vector<torch::Tensor>& masks,
                                           int64_t last_row);
  std::shared_ptr<BiWorkspace> bi_work_;
  std::mutex bi_mutex_;
  std::vector<torch::Tensor> raw_step(KvCache& cache, const torch::Tensor& cond, const torch::Tensor& last_ids);
  // f(p) for every part: on the part pool in inference (no autograd), else in order.
  void for_each_part(const std::function<void(int)>& f) const;
  TransformerConfig config_;
};
TORCH_MODULE(BipoTransformer);

// Loads a transformer checkpoint: a .safetensors (config from __metadata__["config"], as the
// parity files and our own checkpoints carry it) or an official .pth `{'trans': state_dict}`
// (config inferred from the shapes; n_head cannot be, so `n_head` must then be given).
// `n_head` > 0 overrides. The model is returned in eval mode. Throws bipo::Error naming the file.
BipoTransformer load_transformer(const std::string& path, int64_t n_head = 0);
// Saves weights + config (format "bipo-transformer", version 1) as safetensors, atomically.
void save_transformer(const std::string& path, BipoTransformer& model,
                      const std::map<std::string, std::string>& extra_metadata = {});

}  // namespace bipo

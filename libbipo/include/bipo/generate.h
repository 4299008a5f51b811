// Text-to-motion token generation with the BiPO transformer (bipo-model.md §5): 51 joint AR
// steps over all six parts (KV-cached), then refinement of the even positions by sequential
// bidirectional passes; the length is the first END over parts. Batched over conditions.
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <vector>

#include "bipo/transformer.h"

namespace bipo {

struct SampleOptions {
  uint64_t seed = 0;
  bool greedy = false;       // argmax (the official validation) instead of categorical sampling
  double temperature = 1.0;  // > 0; 1 = the official softmax
  int64_t top_k = 0;         // 0 = off (as in the reference); else keep the k largest logits
  bool refine = true;        // false: skip the bidirectional refinement (--no-refine)
  // 0: the official refinement, one bidirectional pass per filled position, left to right.
  // K > 0 (--refine-passes K): a faster decoding that is NOT the official one: K passes over the
  // whole sequence, each sampling every still-masked position and keeping the most confident
  // ceil(left / passes left) of them per part (MaskGIT-style), so the refinement costs K passes
  // instead of one per position (25 for a full-length motion).
  int64_t refine_passes = 0;
  // Forced length in tokens (1..block_size - 1); 0 = from the END predictions. With a forced
  // length L, END is never sampled before L, tokens L.. are END, PAD, ..., and refinement covers
  // the even positions < L only.
  int64_t length = 0;
  bool kv_cache = true;  // false: recompute the prefix at every AR step (the official code path)
  // Per batch row, the seed of that row's own sampling streams (AR phase and refinement), so that
  // a row's draws do not depend on the other rows of its batch, its place in it or the batch
  // size. Empty = one stream for the whole batch, seeded from `seed`. Greedy decoding ignores it.
  std::vector<uint64_t> row_seeds;

  // Throws bipo::Error naming the field and value; `config` bounds `length`.
  void validate(const TransformerConfig& config) const;
};

struct GenerateResult {
  torch::Tensor tokens;   // [B, 6, T] int64, T = block_size - 1: the full refined sequences
  torch::Tensor phase1;   // [B, 6, T] the AR result (before the even positions are masked)
  torch::Tensor lengths;  // [B] int64: min over parts of the first END (T if none)
};

// Tells glibc malloc to keep freed memory in the heap (large mmap threshold, no trimming), so
// that the per-op tensors of the decoding loops reuse warm pages instead of faulting in fresh
// ones (10-15 us per page fault on the target VMs). Process-wide: tools call it once at start.
void keep_freed_memory();

// clip [B, clip_dim] -> tokens. Deterministic for a given seed, options and batch composition.
// The model must be in eval mode. Throws bipo::Error on bad options or shapes.
GenerateResult generate(BipoTransformer& model, const torch::Tensor& clip, const SampleOptions& opts);

// Length rule of the official evaluation: per sample the first END of each part (T if none),
// minimum over parts. tokens [B, 6, T] -> [B].
torch::Tensor decode_lengths(const torch::Tensor& tokens);
// One sample's tokens cut to its length: [6, T] -> [6, L]; L = 0 gives the official [6, 1] of
// token 1.
torch::Tensor cut_tokens(const torch::Tensor& tokens, int64_t length);

// Token sampling of one step. logits [N, 513] -> [N] int64. ban_end removes class END.
// The generator is used only for categorical sampling.
torch::Tensor sample_tokens(const torch::Tensor& logits, const SampleOptions& opts,
                            torch::Generator& gen, bool ban_end = false);
// The distribution that sample_tokens draws from: logits [..., 513] -> probabilities after
// ban_end, the temperature and top-k (greedy: the plain softmax).
torch::Tensor sampling_probs(const torch::Tensor& logits, const SampleOptions& opts, bool ban_end = false);

// A KV cache hit check helper for tests and benches: the AR phase only (no refinement), giving
// the tokens [B, 6, T + 1] before the last one is dropped, and the step logits [B, T + 1, 6, 513].
struct ArTrace {
  torch::Tensor tokens;
  torch::Tensor logits;
};
ArTrace run_ar_phase(BipoTransformer& model, const torch::Tensor& clip, const SampleOptions& opts,
                     const torch::Tensor& prefix = {});

// Fills the positions of `tokens` [B, 6, T] that `fill` [B, 6, T] (bool) marks, one
// bidirectional pass per position that any sample fills, left to right; the known ids stay
// (bit for bit). Those positions are MASK during the passes. ban_end: never sample END.
// Returns the filled tokens [B, 6, T]. With opts.refine_passes = K > 0, the K-pass confidence
// order instead (see SampleOptions::refine_passes).
torch::Tensor fill_masked(BipoTransformer& model, const torch::Tensor& clip, const torch::Tensor& tokens,
                          const torch::Tensor& fill, const SampleOptions& opts, torch::Generator& gen,
                          bool ban_end);
// The same with one generator per batch row (gens.size() == B), or one for all (size 1).
torch::Tensor fill_masked(BipoTransformer& model, const torch::Tensor& clip, const torch::Tensor& tokens,
                          const torch::Tensor& fill, const SampleOptions& opts, std::vector<torch::Generator>& gens,
                          bool ban_end);
// The sampling streams of a batch of B rows: one per row from opts.row_seeds (each XOR `salt`),
// else one from opts.seed XOR salt. Throws bipo::Error when row_seeds has another size than B.
std::vector<torch::Generator> sampling_streams(const SampleOptions& opts, int64_t B, uint64_t salt = 0);
// The salt of the refinement streams (the AR phase uses 0).
constexpr uint64_t kRefineSalt = 0x9e3779b97f4a7c15ULL;

}  // namespace bipo

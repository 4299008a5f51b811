// Motion editing in token space with the BiPO transformer: temporal inpainting, outpainting,
// prefix and suffix completion, arbitrary windows, and body-part editing (regenerate only some
// parts; the others keep their tokens and condition the edit through the coordination layers).
//
// The BiPO repository has no editing code; this follows the BAMM protocol mapped onto BiPO
// (bipo-model.md §6): the known tokens are visible context on both sides (hybrid mask), END is
// written at the sequence length M and PAD after it (the training layout), and the positions to
// regenerate are filled by one bidirectional pass per position, left to right, with END banned so
// that the length stays M. Known tokens are never rewritten: outside the edit they stay bit for bit.
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <string>
#include <vector>

#include "bipo/generate.h"
#include "bipo/transformer.h"

namespace bipo {

constexpr int64_t kFramesPerToken = 4;

struct TokenWindow {
  int64_t begin = 0, end = 0;  // half-open token positions
};

enum class EditTask { kInpaint, kOutpaint, kPrefix, kSuffix };
// "inpaint", "outpaint", "prefix", "suffix"; throws bipo::Error listing them.
EditTask parse_edit_task(const std::string& name);
const char* edit_task_name(EditTask t);

// Token windows to regenerate for a paper task on a sequence of M tokens (BAMM's protocol):
// inpaint  [M/4, M - M/4)               (the middle ~50%)
// outpaint [0, M/4) and [M - M/4, M)    (the outer ~25% at each end)
// prefix   [M/2, M)                     (keep the first half)
// suffix   [0, M - M/2)                 (keep the last half)
// Divisions round down. Throws if M < 2 (nothing would be kept or generated).
std::vector<TokenWindow> task_windows(EditTask task, int64_t M);

// Frame window [a, b) of a motion of n_frames -> the token window covering it:
// [floor(a / 4), ceil(b / 4)), capped at n_frames / 4 tokens. Throws bipo::Error naming the
// window when it is empty or outside [0, n_frames).
TokenWindow frames_to_tokens(int64_t a, int64_t b, int64_t n_frames);
// Parses "A:B[,C:D...]" (frames, half-open). Throws bipo::Error quoting the bad text.
std::vector<std::pair<int64_t, int64_t>> parse_frame_windows(const std::string& text);

struct EditRequest {
  torch::Tensor tokens;              // [6, M] int64 codes 0..511, 1 <= M <= block_size - 1
  std::vector<TokenWindow> windows;  // positions to regenerate (may overlap; clipped to none outside)
  std::vector<int> parts;            // part indices to regenerate; empty = all six
  // Let the model choose where the motion ends. Only for a single window that runs to the end
  // (a prefix edit) over all parts: the kept prefix seeds the AR phase, the rest is generated
  // (and refined) as in generate(), and the length is the first END.
  bool allow_length_change = false;

  // Throws bipo::Error: tokens not [6, M] or not codes (another tokenizer's ids), windows empty
  // or outside [0, M), unknown parts, or allow_length_change on a non-prefix edit.
  void validate(const TransformerConfig& config) const;
  // [6, M] bool: the positions this request regenerates.
  torch::Tensor regenerate_mask() const;
};

// Edits a batch: clip [B, clip_dim], one request per row. Returns the edited tokens, [6, M]
// each ([6, M'] for length-changing edits). Deterministic for a given seed and batch.
std::vector<torch::Tensor> edit_tokens(BipoTransformer& model, const torch::Tensor& clip,
                                       const std::vector<EditRequest>& requests, const SampleOptions& opts);

}  // namespace bipo

// Token records <-> tensors, and the settings the generation tools share.
#pragma once

#include <torch/torch.h>

#include <string>
#include <vector>

#include "motion/core/record.h"

namespace bipo {

// A kTokens record's payload [6, L] (int32 or int64 ids) -> [6, L] int64. Throws bipo::Error
// naming the record when the kind, shape or ids are wrong (codes must be 0..511).
torch::Tensor tokens_from_record(const motion::Record& r);
// [6, L] int64 codes -> a kTokens record (int32 payload) with meta "n_frames" = 4 L.
motion::Record record_from_tokens(const std::string& name, const torch::Tensor& tokens);

// One prompt line of --text-file: "text" or "text#length" (length in frames, a multiple of 4 is
// not required: it is rounded down to whole tokens). Returns the text and the length (0 = none).
// Throws bipo::Error quoting the line for an empty text or a bad length.
std::pair<std::string, int64_t> parse_prompt_line(const std::string& line);
// Checks a caption for generation: non-empty after trimming and at most 1000 characters.
void check_prompt(const std::string& text);

}  // namespace bipo

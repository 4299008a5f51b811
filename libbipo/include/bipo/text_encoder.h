// Text encoders: caption strings -> condition vectors (512-dim for the shipped encoders). One
// interface serves OpenAI's CLIP ViT-B/32 (clip:PATH/ViT-B-32.pt), a CLIP text-tower state_dict
// (clip-state:PATH) and the built-in encoder shipped under models/ (builtin[:PATH]).
#pragma once

#include <torch/torch.h>

#include "bipo/device.h"
#include "bipo/model_paths.h"

#include <memory>
#include <string>
#include <vector>

namespace bipo {

class TextEncoder {
 public:
  virtual ~TextEncoder() = default;
  // [B] captions -> [B, dim()] float32 on CPU.
  virtual torch::Tensor encode(const std::vector<std::string>& texts) = 0;
  virtual int dim() const = 0;
  // Identifies the weights (content hash); keys caches and is recorded in outputs.
  virtual std::string hash() const = 0;
  virtual std::string name() const = 0;  // "clip:ViT-B-32", "builtin"
};

// spec: "clip:PATH" (TorchScript ViT-B-32.pt; the BPE vocabulary is found beside it or with
// `clip_vocab`), "clip-state:PATH" (a text-tower state_dict), "builtin" (models/ default) or
// "builtin:PATH". `device`: "cpu", "cuda", "cuda:N" or "auto" (CUDA when available); CLIP runs in
// fp16 on CUDA and fp32 on CPU. Throws bipo::Error naming the spec.
std::unique_ptr<TextEncoder> make_text_encoder(const std::string& spec,
                                               const std::string& clip_vocab = "",
                                               const std::string& device = "cpu");

// Devices are parsed by bipo::parse_device (bipo/device.h), "auto" included.
// 64-bit FNV-1a of a file's bytes, as 16 hex digits (bipo::Error naming an unreadable file).
std::string file_hash(const std::string& path);
// The default built-in weights: default_builtin_text_path() of bipo/model_paths.h.

}  // namespace bipo

// Text encoders: caption strings -> 512-dim condition vectors. One interface serves OpenAI's
// CLIP ViT-B/32 (clip:PATH/ViT-B-32.pt) and the built-in encoder shipped under models/.
#pragma once

#include <torch/torch.h>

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
// "builtin:PATH". Throws bipo::Error naming the spec.
std::unique_ptr<TextEncoder> make_text_encoder(const std::string& spec, const std::string& clip_vocab = "",
                                               const std::string& device = "cpu");

}  // namespace bipo

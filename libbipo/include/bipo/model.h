// A BiPO model: the transformer checkpoint plus the tokenizer whose tokens it was trained on,
// and the shipped defaults under models/.
//
// A transformer checkpoint written by motion-train-bipo records, in its safetensors metadata,
//   "tokenizer":      the tokenizer's content hash (16 hex digits)
//   "tokenizer_file": the tokenizer's file name, relative to the transformer's folder
//   "text_encoder", "text_encoder_hash": the condition encoder it was trained with
// load_model() finds the tokenizer from an explicit path, else "tokenizer_file" beside the
// model, else tokenizer.tok beside it, and checks that its hash is the recorded one.
#pragma once

#include <torch/torch.h>

#include <map>
#include <memory>
#include <string>

#include "bipo/model_paths.h"
#include "bipo/text_encoder.h"
#include "bipo/tokenizer.h"
#include "bipo/transformer.h"

namespace bipo {

// default_models_dir(), default_model_path(), ...: bipo/model_paths.h.

struct Model {
  std::string path;                      // the transformer file
  BipoTransformer transformer{nullptr};  // eval mode
  std::shared_ptr<Tokenizer> tokenizer;  // null when not requested or (official .pth) not found
  std::map<std::string, std::string> meta;  // the transformer file's metadata (empty for .pth)
  // The text encoder spec the model was trained with ("builtin" when unrecorded).
  std::string text_encoder() const;
  // The recorded tokenizer hash ("" when unrecorded, e.g. an official .pth).
  std::string tokenizer_hash() const;

  // The text encoder to condition this model: `spec` when not empty (then a hash that differs
  // from the recorded "text_encoder_hash" is only reported through *mismatch), else the recorded
  // one. A recorded CLIP encoder ("clip:ViT-B-32") names no file: without `spec` that throws
  // bipo::Error asking for --text-encoder clip:PATH. Without `spec`, a hash that differs from
  // the recorded one throws (the default weights changed since training). Throws when the
  // encoder's dim differs from the transformer's clip_dim. `mismatch` (optional) receives a
  // message when an explicit encoder's hash differs, else "".
  std::unique_ptr<TextEncoder> make_text_encoder(const std::string& spec, const std::string& clip_vocab = "",
                                                 const std::string& device = "cpu",
                                                 std::string* mismatch = nullptr) const;
  // Throws bipo::Error("<what>: ...") naming both hashes when the token record `r` was made by
  // another tokenizer than this model's (the loaded tokenizer, else the recorded hash). Records
  // without a hash pass only when the model knows no hash either.
  void check_tokens(const motion::Record& r, const std::string& what) const;
};

// model_path: "" = default_model_path(). tokenizer_path: "" = resolve as above. A tokenizer whose
// hash differs from the recorded one throws bipo::Error naming both files and both hashes. With
// need_tokenizer a missing tokenizer throws too; without, Model::tokenizer stays null when none
// is found. n_head as load_transformer().
Model load_model(const std::string& model_path, const std::string& tokenizer_path = "",
                 bool need_tokenizer = true, int64_t n_head = 0, torch::Device device = torch::kCPU);

}  // namespace bipo

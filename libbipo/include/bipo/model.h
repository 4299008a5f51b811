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

#include "bipo/tokenizer.h"
#include "bipo/transformer.h"

namespace bipo {

// $BIPO_MODELS_DIR if set, else the models/ folder of the source tree this library was built from.
std::string default_models_dir();
// <models>/bipo.safetensors, <models>/tokenizer.tok, <models>/evaluator.safetensors.
std::string default_model_path();
std::string default_tokenizer_path();
std::string default_evaluator_path();

struct Model {
  std::string path;                      // the transformer file
  BipoTransformer transformer{nullptr};  // eval mode
  std::shared_ptr<Tokenizer> tokenizer;  // null when not requested or (official .pth) not found
  std::map<std::string, std::string> meta;  // the transformer file's metadata (empty for .pth)
  // The text encoder spec the model was trained with ("builtin" when unrecorded).
  std::string text_encoder() const;
};

// model_path: "" = default_model_path(). tokenizer_path: "" = resolve as above. With
// need_tokenizer, a missing tokenizer or a hash that differs from the recorded one throws
// bipo::Error naming both files and both hashes. n_head as load_transformer().
Model load_model(const std::string& model_path, const std::string& tokenizer_path = "",
                 bool need_tokenizer = true, int64_t n_head = 0, torch::Device device = torch::kCPU);

}  // namespace bipo

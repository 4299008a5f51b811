// The built-in text encoder: needs no download. A word vocabulary learned from the training
// captions, a token embedding, a one-layer bidirectional GRU and a linear projection to a
// unit-length 512-dim vector; trained contrastively against motion features (TMR-style InfoNCE,
// see bipo_train/text_train.h). Weights file: safetensors whose __metadata__ has
// format = "bipo-builtin-text", version = "1", the vocabulary (one word per line) and the sizes.
#pragma once

#include <torch/torch.h>

#include <set>
#include <string>
#include <unordered_map>
#include <vector>

#include "bipo/state_dict.h"
#include "bipo/text_encoder.h"

namespace bipo {

// Caption -> words: CLIP's cleaning (ftfy subset, HTML unescape, whitespace, lowercase) and
// pre-tokenization, without the pieces that are only ASCII punctuation.
std::vector<std::string> builtin_words(const std::string& caption);

struct WordVocab {
  static constexpr int kPad = 0;
  static constexpr int kUnk = 1;
  std::vector<std::string> words;  // id -> word; words[0] = "<pad>", words[1] = "<unk>"
  std::unordered_map<std::string, int> index;

  // Words seen at least `min_count` times, most frequent first (ties in byte order).
  static WordVocab build(const std::vector<std::string>& captions, int min_count);
  // From the one-word-per-line metadata form; throws bipo::Error when the specials are missing.
  static WordVocab from_lines(const std::string& lines);
  std::string to_lines() const;
  int id(const std::string& word) const;  // kUnk when absent
  int64_t size() const { return static_cast<int64_t>(words.size()); }
};

struct BuiltinTextConfig {
  int64_t vocab_size = 0;
  int64_t embed_dim = 256;
  int64_t hidden = 256;  // per GRU direction
  int64_t out_dim = 512;
  int64_t max_words = 40;  // longer captions keep their first max_words words
  void validate() const;   // bipo::Error quoting the bad field
};

class BuiltinTextModelImpl : public torch::nn::Module {
 public:
  explicit BuiltinTextModelImpl(const BuiltinTextConfig& config);
  // ids: [B, T] int64 (kPad after each caption), lengths: [B] int64 in [1, T] -> [B, out_dim]
  // unit-length rows.
  torch::Tensor forward(const torch::Tensor& ids, const torch::Tensor& lengths);
  const BuiltinTextConfig& config() const { return config_; }

  torch::nn::Embedding token_embedding{nullptr};
  torch::nn::GRU gru{nullptr};
  torch::nn::Linear proj{nullptr};

 private:
  BuiltinTextConfig config_;
};
TORCH_MODULE(BuiltinTextModel);

// Word lists -> padded [B, T] ids and [B] lengths (an empty caption becomes one kUnk). Unknown
// words go to kUnk and are added to `unknown` when it is not null.
std::pair<torch::Tensor, torch::Tensor> builtin_batch(
    const WordVocab& vocab, const std::vector<std::vector<std::string>>& words, int64_t max_words,
    std::set<std::string>* unknown);

// Writes the text model's weights under their own names plus `extra` tensors (for example the
// motion encoder trained with it, under "motion_encoder."), atomically.
void save_builtin_text(const std::string& path, BuiltinTextModel& model, const WordVocab& vocab,
                       const StateDict& extra = {},
                       const std::map<std::string, std::string>& extra_metadata = {});

struct BuiltinTextWeights {
  BuiltinTextModel model{nullptr};
  WordVocab vocab;
  StateDict extra;  // the keys that are not the text model's
  std::map<std::string, std::string> metadata;
};
// Throws bipo::Error naming the file on a wrong format, "Unsupported builtin text encoder version
// N.", or weights that do not match the sizes in the metadata.
BuiltinTextWeights load_builtin_text(const std::string& path);

class BuiltinTextEncoder : public TextEncoder {
 public:
  explicit BuiltinTextEncoder(const std::string& path);
  // Unknown words are encoded through the <unk> embedding and named once each on stderr.
  torch::Tensor encode(const std::vector<std::string>& texts) override;
  int dim() const override;
  std::string hash() const override { return hash_; }
  std::string name() const override { return "builtin"; }
  const WordVocab& vocab() const { return weights_.vocab; }

 private:
  BuiltinTextWeights weights_;
  std::string hash_;
  std::set<std::string> warned_;
};

}  // namespace bipo

#include "bipo/text_encoder.h"

#include <cstdio>
#include <cstdlib>
#include <filesystem>

#include "bipo/builtin_text.h"
#include "bipo/clip_text.h"
#include "bipo/error.h"
#include "motion/text/clip_tokenizer.h"

namespace bipo {
namespace {

constexpr const char* kVocabName = "bpe_simple_vocab_16e6.txt.gz";

std::string find_vocab(const std::string& weights, const std::string& clip_vocab) {
  if (!clip_vocab.empty()) return clip_vocab;
  const auto beside = (std::filesystem::path(weights).parent_path() / kVocabName).string();
  if (std::filesystem::exists(beside)) return beside;
  throw Error("no CLIP vocabulary: '" + beside + "' does not exist; pass --clip-vocab PATH/" +
              kVocabName);
}

// Shared by both CLIP paths: tokenize, run, name and hash.
class ClipEncoderBase : public TextEncoder {
 public:
  ClipEncoderBase(const std::string& weights, const std::string& vocab, std::string kind)
      : tokenizer_(vocab),
        name_("clip:" + std::filesystem::path(weights).stem().string()),
        hash_(kind + "-" + file_hash(weights) + "-" + file_hash(vocab)) {}
  torch::Tensor encode(const std::vector<std::string>& texts) override {
    if (texts.empty()) return torch::zeros({0, dim()});
    auto ids = tokenizer_.tokenize(texts);
    const auto tokens =
        torch::from_blob(
            ids.data(), {static_cast<int64_t>(texts.size()), motion::ClipTokenizer::kContextLength},
            torch::kLong)
            .clone();
    return run(tokens);
  }
  std::string hash() const override { return hash_; }
  std::string name() const override { return name_; }

 protected:
  virtual torch::Tensor run(const torch::Tensor& tokens) = 0;  // [B, 77] -> [B, E] float32 CPU
  void check_vocab(int64_t vocab_size, const std::string& weights) const {
    if (vocab_size >= 0 && vocab_size != motion::ClipTokenizer::kVocabSize)
      throw Error("'" + weights + "' has a " + std::to_string(vocab_size) +
                  "-token vocabulary, the CLIP tokenizer needs " +
                  std::to_string(motion::ClipTokenizer::kVocabSize));
  }
  motion::ClipTokenizer tokenizer_;
  std::string name_, hash_;
};

class ClipScriptedEncoder : public ClipEncoderBase {
 public:
  ClipScriptedEncoder(const std::string& weights, const std::string& vocab,
                      const torch::Device& device)
      : ClipEncoderBase(weights, vocab, "clip"), clip_(weights, device) {
    check_vocab(clip_.vocab_size(), weights);
    torch::NoGradGuard ng;
    auto probe =
        torch::zeros({1, motion::ClipTokenizer::kContextLength}, torch::kLong);  // SOT EOT 0...
    probe[0][0] = motion::ClipTokenizer::kSot;
    probe[0][1] = motion::ClipTokenizer::kEot;
    dim_ = static_cast<int>(run(probe).size(1));
  }
  int dim() const override { return dim_; }

 protected:
  torch::Tensor run(const torch::Tensor& tokens) override { return clip_.encode_tokens(tokens); }

 private:
  ClipScriptedText clip_;
  int dim_ = 0;
};

class ClipStateEncoder : public ClipEncoderBase {
 public:
  ClipStateEncoder(const std::string& weights, const std::string& vocab,
                   const torch::Device& device)
      : ClipEncoderBase(weights, vocab, "clip-state"),
        tower_(load_clip_text_tower(weights, device)) {
    check_vocab(tower_->config().vocab_size, weights);
    if (tower_->config().context_length != motion::ClipTokenizer::kContextLength)
      throw Error("'" + weights + "' has context length " +
                  std::to_string(tower_->config().context_length) + ", the CLIP tokenizer makes " +
                  std::to_string(motion::ClipTokenizer::kContextLength));
  }
  int dim() const override { return static_cast<int>(tower_->config().embed_dim); }

 protected:
  torch::Tensor run(const torch::Tensor& tokens) override {
    torch::NoGradGuard ng;
    return tower_->forward(tokens).to(torch::kCPU, torch::kFloat);  // BiPO calls .float()
  }

 private:
  ClipTextTower tower_;
};

}  // namespace

std::string file_hash(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) throw Error("cannot open '" + path + "' to hash it");
  uint64_t h = 1469598103934665603ull;
  std::vector<unsigned char> buf(1 << 20);
  size_t n;
  while ((n = std::fread(buf.data(), 1, buf.size(), f)) > 0)
    for (size_t i = 0; i < n; ++i) h = (h ^ buf[i]) * 1099511628211ull;
  const bool err = std::ferror(f);
  std::fclose(f);
  if (err) throw Error("reading '" + path + "' to hash it failed");
  char hex[17];
  std::snprintf(hex, sizeof(hex), "%016llx", static_cast<unsigned long long>(h));
  return hex;
}

std::unique_ptr<TextEncoder> make_text_encoder(const std::string& spec,
                                               const std::string& clip_vocab,
                                               const std::string& device) {
  try {
    const auto colon = spec.find(':');
    const std::string kind = spec.substr(0, colon);
    const std::string path = colon == std::string::npos ? "" : spec.substr(colon + 1);
    if (kind == "builtin") {
      const std::string p = path.empty() ? default_builtin_text_path() : path;
      if (!std::filesystem::exists(p))
        throw Error("no weights file '" + p + "' (set BIPO_MODELS_DIR or use builtin:PATH)");
      return std::make_unique<BuiltinTextEncoder>(p);
    }
    if (kind != "clip" && kind != "clip-state")
      throw Error("unknown text encoder kind '" + kind +
                  "' (expected clip:PATH, clip-state:PATH, builtin or builtin:PATH)");
    if (path.empty()) throw Error(kind + " needs a path: " + kind + ":PATH");
    if (!std::filesystem::exists(path)) throw Error("no such file '" + path + "'");
    const auto dev = parse_device(device);
    const auto vocab = find_vocab(path, clip_vocab);
    if (kind == "clip") return std::make_unique<ClipScriptedEncoder>(path, vocab, dev);
    return std::make_unique<ClipStateEncoder>(path, vocab, dev);
  } catch (const std::exception& e) {
    throw Error("text encoder '" + spec + "': " + e.what());
  }
}

}  // namespace bipo

#include "bipo/model.h"

#include <fmt/format.h>

#include <cstdlib>
#include <filesystem>

#include "bipo/error.h"
#include "bipo/state_dict.h"

namespace fs = std::filesystem;

namespace bipo {

std::string Model::text_encoder() const {
  const auto it = meta.find("text_encoder");
  if (it == meta.end() || it->second.empty() || it->second == "builtin") return "builtin";
  return it->second;
}

std::string Model::tokenizer_hash() const {
  const auto it = meta.find("tokenizer");
  return it == meta.end() ? "" : it->second;
}

std::unique_ptr<TextEncoder> Model::make_text_encoder(const std::string& spec, const std::string& clip_vocab,
                                                      const std::string& device, std::string* mismatch) const {
  if (mismatch) mismatch->clear();
  const std::string recorded = text_encoder();
  std::string use = spec.empty() ? recorded : spec;
  if (spec.empty() && use.rfind("clip:", 0) == 0 && !fs::exists(use.substr(5)))
    throw Error(fmt::format("'{}' was trained with text encoder '{}': give --text-encoder clip:PATH/ViT-B-32.pt",
                            path, recorded));
  auto enc = bipo::make_text_encoder(use, clip_vocab, device);
  const auto h = meta.find("text_encoder_hash");
  if (h != meta.end() && !h->second.empty() && h->second != enc->hash()) {
    const std::string msg = fmt::format("'{}' was trained with text encoder '{}' ({}), but '{}' is {}", path,
                                        recorded, h->second, use, enc->hash());
    if (spec.empty()) throw Error(msg + "; give --text-encoder with the weights it was trained with");
    if (mismatch) *mismatch = msg;
  }
  if (!transformer.is_empty() && enc->dim() != transformer->config().clip_dim)
    throw Error(fmt::format("text encoder '{}' gives {}-dim features, '{}' expects {}", use, enc->dim(), path,
                            transformer->config().clip_dim));
  return enc;
}

void Model::check_tokens(const motion::Record& r, const std::string& what) const {
  if (tokenizer) return tokenizer->check_token_record(r, what);
  if (r.kind != motion::RecordKind::kTokens)
    throw Error(fmt::format("{}: expected a tokens record, got {}", what, motion::record_kind_name(r.kind)));
  const std::string want = tokenizer_hash();
  const bool has = r.meta.contains("tokenizer") && r.meta["tokenizer"].is_string();
  if (want.empty()) return;
  if (!has) throw Error(fmt::format("{}: the tokens carry no tokenizer hash (meta \"tokenizer\"); '{}' needs tokens of "
                                    "tokenizer {}", what, path, want));
  const std::string got = r.meta["tokenizer"].get<std::string>();
  if (got != want)
    throw Error(fmt::format("{}: the tokens were made by tokenizer {}, but '{}' was trained on tokenizer {}; "
                            "tokenize again with that tokenizer", what, got, path, want));
}

Model load_model(const std::string& model_path, const std::string& tokenizer_path, bool need_tokenizer,
                 int64_t n_head, torch::Device device) {
  Model m;
  m.path = model_path.empty() ? default_model_path() : model_path;
  if (!fs::exists(m.path)) {
    if (model_path.empty())
      throw Error(fmt::format("no default model '{}' (set BIPO_MODELS_DIR or give --model)", m.path));
    throw Error(fmt::format("'{}': no such model file", m.path));
  }
  const bool safetensors = fs::path(m.path).extension() == ".safetensors";
  if (safetensors) m.meta = read_safetensors(m.path).metadata;
  m.transformer = load_transformer(m.path, n_head);
  m.transformer->to(device);
  m.transformer->eval();
  std::string tp = tokenizer_path;
  const fs::path dir = fs::path(m.path).parent_path();
  if (tp.empty()) {
    const auto it = m.meta.find("tokenizer_file");
    if (it != m.meta.end() && !it->second.empty() && fs::exists(dir / it->second)) tp = (dir / it->second).string();
    else if (fs::exists(dir / "tokenizer.tok")) tp = (dir / "tokenizer.tok").string();
  }
  if (tp.empty()) {
    if (!need_tokenizer) return m;
    throw Error(fmt::format("'{}': no tokenizer found beside the model (give --tokenizer FILE.tok)", m.path));
  }
  m.tokenizer = std::make_shared<Tokenizer>(Tokenizer::load(tp, device));
  const auto h = m.meta.find("tokenizer");
  if (h != m.meta.end() && !h->second.empty() && h->second != m.tokenizer->hash())
    throw Error(fmt::format("'{}' was trained on tokens of tokenizer {}, but '{}' is tokenizer {}", m.path, h->second,
                            tp, m.tokenizer->hash()));
  return m;
}

}  // namespace bipo

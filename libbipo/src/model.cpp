#include "bipo/model.h"

#include <fmt/format.h>

#include <cstdlib>
#include <filesystem>

#include "bipo/error.h"
#include "bipo/state_dict.h"

#ifndef BIPO_MODELS_DIR_DEFAULT
#define BIPO_MODELS_DIR_DEFAULT "models"
#endif

namespace fs = std::filesystem;

namespace bipo {

std::string default_models_dir() {
  const char* env = std::getenv("BIPO_MODELS_DIR");
  return env && *env ? env : BIPO_MODELS_DIR_DEFAULT;
}
std::string default_model_path() { return (fs::path(default_models_dir()) / "bipo.safetensors").string(); }
std::string default_tokenizer_path() { return (fs::path(default_models_dir()) / "tokenizer.tok").string(); }
std::string default_evaluator_path() { return (fs::path(default_models_dir()) / "evaluator.safetensors").string(); }

std::string Model::text_encoder() const {
  const auto it = meta.find("text_encoder");
  if (it == meta.end() || it->second.empty() || it->second == "builtin") return "builtin";
  return it->second;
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
  if (!need_tokenizer && tokenizer_path.empty()) return m;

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

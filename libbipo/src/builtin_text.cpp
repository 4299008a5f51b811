#include "bipo/builtin_text.h"

#include <algorithm>
#include <iostream>

#include "bipo/error.h"
#include "motion/text/clip_tokenizer.h"

namespace bipo {
namespace {

constexpr const char* kFormat = "bipo-builtin-text";
constexpr int kVersion = 1;

bool is_ascii_punct_only(const std::string& s) {
  for (unsigned char c : s)
    if (c >= 0x80 || std::isalnum(c)) return false;
  return true;
}

int64_t meta_int(const std::map<std::string, std::string>& m, const std::string& key,
                 const std::string& path) {
  const auto it = m.find(key);
  if (it == m.end())
    throw Error("builtin text encoder '" + path + "': metadata has no '" + key + "'");
  try {
    return std::stoll(it->second);
  } catch (const std::exception&) {
    throw Error("builtin text encoder '" + path + "': metadata '" + key + "' is not an integer: '" +
                it->second + "'");
  }
}

}  // namespace

std::vector<std::string> builtin_words(const std::string& caption) {
  std::vector<std::string> out;
  try {
    for (auto& piece : motion::clip_pre_tokenize(motion::clip_clean_text(caption)))
      if (!is_ascii_punct_only(piece)) out.push_back(std::move(piece));
  } catch (const std::exception& e) {
    throw Error(std::string("builtin text encoder: ") + e.what());
  }
  return out;
}

WordVocab WordVocab::build(const std::vector<std::string>& captions, int min_count) {
  std::unordered_map<std::string, int64_t> counts;
  for (const auto& c : captions)
    for (const auto& w : builtin_words(c)) ++counts[w];
  std::vector<std::pair<std::string, int64_t>> sorted(counts.begin(), counts.end());
  std::sort(sorted.begin(), sorted.end(), [](const auto& a, const auto& b) {
    return a.second != b.second ? a.second > b.second : a.first < b.first;
  });
  WordVocab v;
  v.words = {"<pad>", "<unk>"};
  for (const auto& [w, n] : sorted)
    if (n >= min_count) v.words.push_back(w);
  for (size_t i = 0; i < v.words.size(); ++i) v.index.emplace(v.words[i], static_cast<int>(i));
  return v;
}

WordVocab WordVocab::from_lines(const std::string& lines) {
  WordVocab v;
  size_t pos = 0;
  while (pos <= lines.size()) {
    size_t eol = lines.find('\n', pos);
    if (eol == std::string::npos) eol = lines.size();
    if (eol > pos) v.words.push_back(lines.substr(pos, eol - pos));
    pos = eol + 1;
  }
  if (v.words.size() < 2 || v.words[0] != "<pad>" || v.words[1] != "<unk>")
    throw Error("builtin text vocabulary must start with <pad> and <unk>");
  for (size_t i = 0; i < v.words.size(); ++i) v.index.emplace(v.words[i], static_cast<int>(i));
  return v;
}

std::string WordVocab::to_lines() const {
  std::string out;
  for (const auto& w : words) out += w + "\n";
  return out;
}

int WordVocab::id(const std::string& word) const {
  const auto it = index.find(word);
  return it == index.end() ? kUnk : it->second;
}

void BuiltinTextConfig::validate() const {
  const auto pos = [](int64_t v, const char* name) {
    if (v <= 0)
      throw Error(std::string("builtin text config: ") + name + " must be positive, got " +
                  std::to_string(v));
  };
  if (vocab_size < 2)
    throw Error("builtin text config: vocab_size must be at least 2, got " +
                std::to_string(vocab_size));
  pos(embed_dim, "embed_dim");
  pos(hidden, "hidden");
  pos(out_dim, "out_dim");
  pos(max_words, "max_words");
}

BuiltinTextModelImpl::BuiltinTextModelImpl(const BuiltinTextConfig& config) : config_(config) {
  config_.validate();
  token_embedding = register_module(
      "token_embedding",
      torch::nn::Embedding(torch::nn::EmbeddingOptions(config_.vocab_size, config_.embed_dim)));
  gru =
      register_module("gru", torch::nn::GRU(torch::nn::GRUOptions(config_.embed_dim, config_.hidden)
                                                .batch_first(true)
                                                .bidirectional(true)));
  proj = register_module("proj", torch::nn::Linear(2 * config_.hidden, config_.out_dim));
}

torch::Tensor BuiltinTextModelImpl::forward(const torch::Tensor& ids,
                                            const torch::Tensor& lengths) {
  if (ids.dim() != 2 || lengths.dim() != 1 || lengths.size(0) != ids.size(0))
    throw Error("builtin text model: expected ids [B, T] and lengths [B]");
  const auto dev = token_embedding->weight.device();
  const auto x = token_embedding->forward(ids.to(dev));  // [B, T, E]
  const auto packed = torch::nn::utils::rnn::pack_padded_sequence(
      x, lengths.to(torch::kCPU, torch::kLong), true, false);
  const auto h = std::get<1>(gru->forward_with_packed_input(packed));  // [2, B, H]
  const auto both = torch::cat({h[0], h[1]}, -1);                      // [B, 2H]
  return torch::nn::functional::normalize(proj->forward(both),
                                          torch::nn::functional::NormalizeFuncOptions().dim(-1));
}

std::pair<torch::Tensor, torch::Tensor> builtin_batch(
    const WordVocab& vocab, const std::vector<std::vector<std::string>>& words, int64_t max_words,
    std::set<std::string>* unknown) {
  int64_t t = 1;
  for (const auto& w : words)
    t = std::max<int64_t>(t, std::min<int64_t>(max_words, static_cast<int64_t>(w.size())));
  auto ids = torch::zeros({static_cast<int64_t>(words.size()), t}, torch::kLong);
  auto lengths = torch::ones({static_cast<int64_t>(words.size())}, torch::kLong);
  auto* pi = ids.data_ptr<int64_t>();
  auto* pl = lengths.data_ptr<int64_t>();
  for (size_t b = 0; b < words.size(); ++b) {
    const int64_t n = std::min<int64_t>(max_words, static_cast<int64_t>(words[b].size()));
    if (n == 0) {
      pi[b * t] = WordVocab::kUnk;
      continue;
    }
    pl[b] = n;
    for (int64_t i = 0; i < n; ++i) {
      const int id = vocab.id(words[b][static_cast<size_t>(i)]);
      if (id == WordVocab::kUnk && unknown) unknown->insert(words[b][static_cast<size_t>(i)]);
      pi[b * t + i] = id;
    }
  }
  return {ids, lengths};
}

void save_builtin_text(const std::string& path, BuiltinTextModel& model, const WordVocab& vocab,
                       const StateDict& extra,
                       const std::map<std::string, std::string>& extra_metadata) {
  StateDict sd = module_state(*model);
  for (auto& [k, v] : sd) v = v.to(torch::kCPU, torch::kFloat).contiguous();
  for (const auto& [k, v] : extra) {
    if (sd.count(k))
      throw Error("save_builtin_text: extra key '" + k + "' collides with a text model key");
    sd[k] = v.to(torch::kCPU).contiguous();
  }
  const auto& c = model->config();
  auto meta = extra_metadata;
  meta["format"] = kFormat;
  meta["version"] = std::to_string(kVersion);
  meta["vocab"] = vocab.to_lines();
  meta["vocab_size"] = std::to_string(c.vocab_size);
  meta["embed_dim"] = std::to_string(c.embed_dim);
  meta["hidden"] = std::to_string(c.hidden);
  meta["out_dim"] = std::to_string(c.out_dim);
  meta["max_words"] = std::to_string(c.max_words);
  write_safetensors(path, sd, meta);
}

BuiltinTextWeights load_builtin_text(const std::string& path) {
  try {
    auto nt = read_safetensors(path);
    const auto& m = nt.metadata;
    const auto f = m.find("format");
    if (f == m.end() || f->second != kFormat)
      throw Error(std::string("not a builtin text encoder (metadata format is '") +
                  (f == m.end() ? "" : f->second) + "', expected '" + kFormat + "')");
    const int64_t version = meta_int(m, "version", path);
    if (version != kVersion)
      throw Error("Unsupported builtin text encoder version " + std::to_string(version) + ".");
    BuiltinTextWeights w;
    w.metadata = m;
    const auto vit = m.find("vocab");
    if (vit == m.end()) throw Error("metadata has no 'vocab'");
    w.vocab = WordVocab::from_lines(vit->second);
    BuiltinTextConfig c;
    c.vocab_size = meta_int(m, "vocab_size", path);
    c.embed_dim = meta_int(m, "embed_dim", path);
    c.hidden = meta_int(m, "hidden", path);
    c.out_dim = meta_int(m, "out_dim", path);
    c.max_words = meta_int(m, "max_words", path);
    if (c.vocab_size != w.vocab.size())
      throw Error("metadata vocab_size " + std::to_string(c.vocab_size) +
                  " but the vocabulary lists " + std::to_string(w.vocab.size()) + " words");
    w.model = BuiltinTextModel(c);
    StateDict text;
    for (auto& [k, v] : nt.tensors) {
      const bool mine = k.rfind("token_embedding.", 0) == 0 || k.rfind("gru.", 0) == 0 ||
                        k.rfind("proj.", 0) == 0;
      (mine ? text : w.extra)[k] = v;
    }
    load_into(*w.model, text, "builtin text model");
    w.model->eval();
    return w;
  } catch (const std::exception& e) {
    throw Error("loading builtin text encoder '" + path + "': " + e.what());
  }
}

BuiltinTextEncoder::BuiltinTextEncoder(const std::string& path)
    : weights_(load_builtin_text(path)), hash_("builtin-" + file_hash(path)) {}

int BuiltinTextEncoder::dim() const { return static_cast<int>(weights_.model->config().out_dim); }

torch::Tensor BuiltinTextEncoder::encode(const std::vector<std::string>& texts) {
  std::vector<std::vector<std::string>> words;
  words.reserve(texts.size());
  for (const auto& t : texts) words.push_back(builtin_words(t));
  std::set<std::string> unknown;
  auto [ids, lengths] =
      builtin_batch(weights_.vocab, words, weights_.model->config().max_words, &unknown);
  std::vector<std::string> fresh;
  for (const auto& w : unknown)
    if (warned_.insert(w).second) fresh.push_back(w);
  if (!fresh.empty()) {
    std::string list;
    for (const auto& w : fresh) list += (list.empty() ? "'" : ", '") + w + "'";
    std::cerr << "warning: builtin text encoder: unknown word(s) " << list
              << " (encoded as <unk>)\n";
  }
  if (texts.empty()) return torch::zeros({0, dim()});
  torch::NoGradGuard ng;
  return weights_.model->forward(ids, lengths).to(torch::kCPU, torch::kFloat);
}

}  // namespace bipo

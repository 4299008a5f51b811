#include "bipo/tokenizer.h"

#include <fmt/format.h>

#include <map>

#include "bipo/convert.h"
#include "bipo/error.h"
#include "bipo/threads.h"
#include "bipo/state_dict.h"
#include "motion/core/error.h"
#include "motion/core/parts.h"

namespace bipo {
namespace {

std::string shape_of(const torch::Tensor& t) { return fmt::format("[{}]", fmt::join(t.sizes(), ", ")); }

const motion::PartLayout& layout_for(const VQConfig& cfg, int feature_dim) {
  const motion::PartLayout* L = nullptr;
  try {
    L = &motion::PartLayout::by_feature_dim(feature_dim);
  } catch (const std::exception& e) {
    throw Error(fmt::format("tokenizer: {}", e.what()));
  }
  if (L->n_parts() != cfg.n_parts())
    throw Error(fmt::format("tokenizer: the '{}' layout has {} parts, the VQ config {}", L->name,
                            L->n_parts(), cfg.n_parts()));
  for (int p = 0; p < cfg.n_parts(); ++p)
    if (L->part_names[p] != cfg.parts[p].name || L->part_dim(p) != cfg.parts[p].input_dim)
      throw Error(fmt::format("tokenizer: VQ part {} is '{}' ({} dims), the '{}' layout has '{}' "
                              "({} dims)",
                              p, cfg.parts[p].name, cfg.parts[p].input_dim, L->name,
                              L->part_names[p], L->part_dim(p)));
  return *L;
}

}  // namespace

uint64_t fnv1a64(const void* data, size_t size, uint64_t h) {
  const auto* p = static_cast<const uint8_t*>(data);
  for (size_t i = 0; i < size; ++i) {
    h ^= p[i];
    h *= 0x100000001b3ULL;
  }
  return h;
}

Tokenizer::Tokenizer(VQConfig cfg, motion::Normalizer norm, torch::Device device)
    : cfg_(std::move(cfg)), norm_(std::move(norm)), device_(device) {
  cfg_.validate();
  const int D = norm_.dim();
  if (norm_.mean.numel() != norm_.std.numel() || D == 0)
    throw Error(fmt::format("tokenizer: normalization mean has {} values and std {}",
                            norm_.mean.numel(), norm_.std.numel()));
  for (int d = 0; d < D; ++d)
    if (!(norm_.std.data[d] > 0.0f) || !std::isfinite(norm_.std.data[d]) ||
        !std::isfinite(norm_.mean.data[d]))
      throw Error(fmt::format("tokenizer: normalization std[{}] = {} (must be finite and > 0)", d,
                              norm_.std.data[d]));
  const auto& L = layout_for(cfg_, D);
  net_ = PartVQVAE(cfg_);
  net_->to(device_);
  net_->eval();
  mean_ = to_tensor(norm_.mean).view({D}).to(device_);
  std_ = to_tensor(norm_.std).view({D}).to(device_);
  // Merge plan: for every feature index, its copies in the layout's summation order.
  std::vector<int> order = L.shared_sum_order;
  for (int p = 0; p < L.n_parts(); ++p)
    if (std::find(order.begin(), order.end(), p) == order.end()) order.push_back(p);
  std::vector<std::vector<std::pair<int, int64_t>>> src(D);
  for (int p : order)
    for (int s = 0; s < L.part_dim(p); ++s) src[L.indices[p][s]].push_back({p, s});
  std::vector<int64_t> shared;
  for (int d = 0; d < D; ++d) {
    if (src[d].empty()) throw Error(fmt::format("tokenizer: feature {} is in no part", d));
    if (src[d].size() > 1) {
      shared.push_back(d);
      shared_sources_.push_back(src[d]);
    }
  }
  for (int p = 0; p < L.n_parts(); ++p)
    part_index_.push_back(
        torch::tensor(std::vector<int64_t>(L.indices[p].begin(), L.indices[p].end())).to(device_));
  shared_index_ = torch::tensor(shared, torch::kInt64).to(device_);
  hash_ = compute_hash();
}

std::string Tokenizer::config_string() const {
  nlohmann::json c;
  c["vq"] = cfg_.to_json();
  c["feature_dim"] = norm_.dim();
  c["layout"] = motion::PartLayout::by_feature_dim(norm_.dim()).name;
  c["fps"] = norm_.dim() == 251 ? 12.5 : 20.0;
  return c.dump();
}

std::string Tokenizer::compute_hash() const {
  const std::string cs = config_string();
  uint64_t h = fnv1a64(cs.data(), cs.size());
  auto sd = module_state(*net_);
  sd["norm.mean"] = mean_;
  sd["norm.std"] = std_;
  for (const auto& [k, v0] : sd) {
    const auto v = v0.detach().to(torch::kCPU).contiguous();
    h = fnv1a64(k.data(), k.size() + 1, h);  // with the terminating NUL as a separator
    const std::string meta = fmt::format("{}{}", c10::toString(v.scalar_type()), shape_of(v));
    h = fnv1a64(meta.data(), meta.size(), h);
    h = fnv1a64(v.data_ptr(), static_cast<size_t>(v.numel() * v.element_size()), h);
  }
  return fmt::format("{:016x}", h);
}

const std::string& Tokenizer::update_hash() {
  hash_ = compute_hash();
  return hash_;
}

std::string Tokenizer::save(const std::string& path) const {
  auto sd = module_state(*net_);
  sd["norm.mean"] = mean_;
  sd["norm.std"] = std_;
  const std::string h = compute_hash();
  write_safetensors(path, sd,
                    {{"format", kTokenizerFormat},
                     {"version", std::to_string(kTokenizerVersion)},
                     {"config", config_string()},
                     {"train", train_info_.dump()},
                     {"hash", h}});
  return h;
}

Tokenizer Tokenizer::load(const std::string& path, torch::Device device) {
  const std::string what = fmt::format("loading tokenizer '{}'", path);
  NamedTensors nt;
  try {
    nt = read_safetensors(path);
  } catch (const std::exception& e) {
    throw Error(fmt::format("{}: {}", what, e.what()));
  }
  auto meta = [&](const char* k) -> const std::string& {
    const auto it = nt.metadata.find(k);
    if (it == nt.metadata.end())
      throw Error(fmt::format("{}: no '{}' in the metadata", what, k));
    return it->second;
  };
  const auto fmt_it = nt.metadata.find("format");
  if (fmt_it == nt.metadata.end() || fmt_it->second != kTokenizerFormat)
    throw Error(fmt::format("{}: not a bipo tokenizer (metadata format '{}', expected '{}'); "
                            "official checkpoints are imported with motion-import-vq",
                            what, fmt_it == nt.metadata.end() ? "" : fmt_it->second,
                            kTokenizerFormat));
  int version = 0;
  try {
    version = std::stoi(meta("version"));
  } catch (const Error&) {
    throw;
  } catch (const std::exception&) {
    throw Error(fmt::format("{}: bad version '{}'", what, meta("version")));
  }
  if (version != kTokenizerVersion)
    throw Error(fmt::format("{}: Unsupported tokenizer version {}.", what, version));
  try {
    const auto cfg_json = nlohmann::json::parse(meta("config"));
    const VQConfig cfg = VQConfig::from_json(cfg_json.at("vq"));
    motion::Normalizer norm;
    for (const char* k : {"norm.mean", "norm.std"})
      if (!nt.tensors.count(k)) throw Error(fmt::format("no tensor '{}'", k));
    norm.mean = to_float_array(nt.tensors.at("norm.mean"));
    norm.std = to_float_array(nt.tensors.at("norm.std"));
    const auto& fdim = cfg_json.at("feature_dim");
    if (!fdim.is_number_integer()) throw Error(fmt::format("config feature_dim {} is not an integer", fdim.dump()));
    if (norm.mean.ndim() != 1 || norm.mean.numel() != fdim.get<int64_t>())
      throw Error(fmt::format("norm.mean has shape {}, config feature_dim {}",
                              motion::shape_str(norm.mean.shape), cfg_json.at("feature_dim").dump()));
    Tokenizer tok(cfg, std::move(norm), device);
    StateDict sd = nt.tensors;
    sd.erase("norm.mean");
    sd.erase("norm.std");
    load_into(*tok.net_, sd, "weights");
    if (nt.metadata.count("train")) tok.train_info_ = nlohmann::json::parse(nt.metadata.at("train"));
    tok.hash_ = tok.compute_hash();
    if (tok.hash_ != meta("hash"))
      throw Error(fmt::format("content hash mismatch: the metadata says {}, the contents give {} "
                              "(corrupt or edited file)",
                              meta("hash"), tok.hash_));
    return tok;
  } catch (const std::exception& e) {
    throw Error(fmt::format("{}: {}", what, e.what()));
  }
}

Tokenizer Tokenizer::from_official(const std::string& weights, const VQConfig& cfg,
                                   motion::Normalizer norm, torch::Device device) {
  Tokenizer tok(cfg, std::move(norm), device);
  StateDict sd = load_state_dict(weights, "net");
  // Official files hold only "vqvae.*" keys; an export may have been saved without the prefix.
  if (!sd.empty() && sd.begin()->first.rfind("vqvae.", 0) != 0) {
    StateDict prefixed;
    for (auto& [k, v] : sd) prefixed["vqvae." + k] = v;
    sd = std::move(prefixed);
  }
  load_into(*tok.net_, sd, fmt::format("'{}'", weights));
  tok.train_info_ = {{"imported_from", weights}};
  tok.hash_ = tok.compute_hash();
  return tok;
}

torch::Tensor Tokenizer::normalize(const torch::Tensor& x) const { return (x - mean_) / std_; }
torch::Tensor Tokenizer::denormalize(const torch::Tensor& x) const { return x * std_ + mean_; }

std::vector<torch::Tensor> Tokenizer::split(const torch::Tensor& feats) const {
  if (feats.dim() != 3 || feats.size(2) != norm_.dim())
    throw Error(fmt::format("split: expected features [B, T, {}], got {}", norm_.dim(), shape_of(feats)));
  std::vector<torch::Tensor> parts;
  for (const auto& idx : part_index_) parts.push_back(feats.index_select(2, idx));
  return parts;
}

torch::Tensor Tokenizer::merge(const std::vector<torch::Tensor>& parts) const {
  if (static_cast<int>(parts.size()) != cfg_.n_parts())
    throw Error(fmt::format("merge: expected {} parts, got {}", cfg_.n_parts(), parts.size()));
  const auto& p0 = parts[0];
  auto out = torch::empty({p0.size(0), p0.size(1), norm_.dim()}, p0.options());
  for (int p = 0; p < cfg_.n_parts(); ++p) out.index_copy_(2, part_index_[p], parts[p]);
  if (shared_index_.numel() > 0) {
    // Shared indices: the copies summed in the layout's order, then divided by their count
    // (t2m joint 9: (L_Arm + R_Arm + Backbone) / 3, as parts2whole's 'Avg').
    std::vector<torch::Tensor> cols;
    for (const auto& src : shared_sources_) {
      auto s = parts[src[0].first].select(2, src[0].second);
      for (size_t k = 1; k < src.size(); ++k) s = s + parts[src[k].first].select(2, src[k].second);
      cols.push_back(s / static_cast<double>(src.size()));
    }
    out.index_copy_(2, shared_index_, torch::stack(cols, 2));
  }
  return out;
}

std::vector<motion::Array<int32_t>> Tokenizer::tokenize(const std::vector<motion::FloatArray>& clips,
                                                        int max_batch) const {
  torch::NoGradGuard ng;
  const int unit = frames_per_token();
  std::vector<motion::Array<int32_t>> out(clips.size());
  std::map<int64_t, std::vector<size_t>> by_len;
  for (size_t i = 0; i < clips.size(); ++i) {
    const auto& c = clips[i];
    if (c.ndim() != 2 || c.dim(1) != norm_.dim() || c.dim(0) < unit)
      throw Error(fmt::format("tokenize: clip {}: expected features [T >= {}, {}], got {}", i, unit,
                              norm_.dim(), motion::shape_str(c.shape)));
    for (float v : c.data)
      if (!std::isfinite(v)) throw Error(fmt::format("tokenize: clip {}: non-finite value", i));
    by_len[c.dim(0) / unit * unit].push_back(i);
  }
  for (const auto& [T, ids] : by_len) {
    for (size_t b0 = 0; b0 < ids.size(); b0 += max_batch) {
      const size_t nb = std::min<size_t>(max_batch, ids.size() - b0);
      auto x = torch::empty({static_cast<int64_t>(nb), T, norm_.dim()});
      for (size_t b = 0; b < nb; ++b)
        std::memcpy(x[b].data_ptr(), clips[ids[b0 + b]].ptr(), sizeof(float) * T * norm_.dim());
      std::vector<torch::Tensor> codes;
      {
        ScopedBlasThreads one(1);  // the same bytes for every BLAS thread count
        codes = net_->encode(split(normalize(x.to(device_))));
      }
      auto stacked = torch::stack(codes, 1).to(torch::kCPU, torch::kInt32).contiguous();  // [B, P, L]
      for (size_t b = 0; b < nb; ++b) out[ids[b0 + b]] = to_int32_array(stacked[b]);
    }
  }
  return out;
}

motion::Array<int32_t> Tokenizer::tokenize(const motion::FloatArray& features) const {
  return tokenize(std::vector<motion::FloatArray>{features})[0];
}

std::vector<motion::FloatArray> Tokenizer::detokenize(const std::vector<motion::Array<int32_t>>& tokens,
                                                      int max_batch) const {
  torch::NoGradGuard ng;
  std::vector<motion::FloatArray> out(tokens.size());
  std::map<int64_t, std::vector<size_t>> by_len;
  for (size_t i = 0; i < tokens.size(); ++i) {
    const auto& t = tokens[i];
    if (t.ndim() != 2 || t.dim(0) != cfg_.n_parts() || t.dim(1) < 1)
      throw Error(fmt::format("detokenize: record {}: expected tokens [{}, L >= 1], got {}", i,
                              cfg_.n_parts(), motion::shape_str(t.shape)));
    for (int p = 0; p < cfg_.n_parts(); ++p)
      for (int64_t l = 0; l < t.dim(1); ++l) {
        const int32_t v = t.data[p * t.dim(1) + l];
        if (v < 0 || v >= cfg_.parts[p].n_codes)
          throw Error(fmt::format("detokenize: record {}: part '{}' token {} = {} is not a code "
                                  "(0..{})",
                                  i, cfg_.parts[p].name, l, v, cfg_.parts[p].n_codes - 1));
      }
    by_len[t.dim(1)].push_back(i);
  }
  for (const auto& [L, ids] : by_len) {
    for (size_t b0 = 0; b0 < ids.size(); b0 += max_batch) {
      const size_t nb = std::min<size_t>(max_batch, ids.size() - b0);
      auto x = torch::empty({static_cast<int64_t>(nb), cfg_.n_parts(), L}, torch::kInt32);
      for (size_t b = 0; b < nb; ++b)
        std::memcpy(x[b].data_ptr(), tokens[ids[b0 + b]].ptr(), sizeof(int32_t) * cfg_.n_parts() * L);
      const auto xd = x.to(device_, torch::kInt64);
      std::vector<torch::Tensor> idx;
      for (int p = 0; p < cfg_.n_parts(); ++p) idx.push_back(xd.select(1, p));
      torch::Tensor feats;
      {
        ScopedBlasThreads one(1);  // the same bytes for every BLAS thread count
        feats = denormalize(merge(net_->decode(idx))).to(torch::kCPU).contiguous();
      }
      for (size_t b = 0; b < nb; ++b) out[ids[b0 + b]] = to_float_array(feats[b]);
    }
  }
  return out;
}

motion::FloatArray Tokenizer::detokenize(const motion::Array<int32_t>& tokens) const {
  return detokenize(std::vector<motion::Array<int32_t>>{tokens})[0];
}

motion::Record Tokenizer::token_record(const motion::Record& source,
                                       const motion::Array<int32_t>& tokens, int64_t n_frames) const {
  motion::Record r = motion::Record::tokens(source.name, tokens);
  r.fps = source.fps;
  r.captions = source.captions;
  r.meta = source.meta;
  r.meta.erase("normalized");
  r.meta["tokenizer"] = hash_;
  if (n_frames < 0) n_frames = source.payload.shape.empty() ? 0 : source.payload.shape[0];
  r.meta["n_frames"] = n_frames;
  return r;
}

void Tokenizer::check_token_record(const motion::Record& r, const std::string& what) const {
  if (r.kind != motion::RecordKind::kTokens)
    throw Error(fmt::format("{}: expected a tokens record, got {}", what,
                            motion::record_kind_name(r.kind)));
  if (!r.meta.contains("tokenizer") || !r.meta["tokenizer"].is_string())
    throw Error(fmt::format("{}: the tokens carry no tokenizer hash (meta \"tokenizer\")", what));
  const std::string h = r.meta["tokenizer"].get<std::string>();
  if (h != hash_)
    throw Error(fmt::format("{}: the tokens were made by tokenizer {}, this model is {}; "
                            "tokenize again with this model",
                            what, h, hash_));
  const auto& s = r.payload.shape;
  if (s.size() != 2 || s[0] != cfg_.n_parts() || s[1] < 1)
    throw Error(fmt::format("{}: expected tokens [{}, L >= 1], got {}", what, cfg_.n_parts(),
                            motion::shape_str(s)));
}

}  // namespace bipo

#include "bipo/transformer.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>

#include "bipo/error.h"
#include "bipo/threads.h"
#include "bipo/state_dict.h"

namespace bipo {

namespace F = torch::nn::functional;

std::string shape_of(const torch::Tensor& t) {
  if (!t.defined()) return "(undefined)";
  return fmt::format("[{}]", fmt::join(t.sizes(), ", "));
}

// ---------------------------------------------------------------------------------------------
// Masks

torch::Tensor causal_visibility(int64_t T) {
  return torch::ones({T, T}, torch::kBool).tril();
}

torch::Tensor hybrid_visibility(const torch::Tensor& a_in) {
  if (a_in.dim() != 2)
    throw Error(fmt::format("hybrid_visibility: expected a [B, T] visibility, got {} dims", a_in.dim()));
  const auto a = a_in.to(torch::kBool);
  const int64_t T = a.size(1);
  auto key_visible = a.unsqueeze(1);                       // [B, 1, T]: a_j
  auto query_masked = a.logical_not().unsqueeze(2);        // [B, T, 1]: !a_i
  auto causal = causal_visibility(T).to(a.device()).unsqueeze(0);  // [1, T, T]: j <= i
  return key_visible.logical_or(query_masked.logical_and(causal));
}

torch::Tensor appended_ids(const torch::Tensor& ids) {
  auto last = ids.select(1, ids.size(1) - 1);
  auto is_end_or_pad = last.eq(kEndId).logical_or(last.eq(kPadId));
  return torch::where(is_end_or_pad, torch::full_like(last, kPadId), torch::full_like(last, kEndId));
}

torch::Tensor bidirectional_sequence_visibility(const torch::Tensor& ids) {
  const int64_t B = ids.size(0);
  auto one = torch::ones({B, 1}, torch::kBool);
  return torch::cat({one, ids.ne(kMaskId), one}, 1);
}

namespace {

// [B, T, T] bool visibility -> [B, 1, T, T] additive float mask (0 visible, -inf hidden).
torch::Tensor additive(const torch::Tensor& visible) {
  auto m = torch::zeros(visible.sizes(), torch::kFloat);
  m.masked_fill_(visible.logical_not(), -std::numeric_limits<float>::infinity());
  return m.unsqueeze(1);
}

// Linear layers of inference. A single input row (an AR step at batch 1, the one-row last
// layer) goes through a matrix-vector product: OpenBLAS streams the weights once there, while
// its GEMM packs them first, which made these calls 2.5x slower (bench_generate_torch). Other
// inputs, and anything that records autograd, take the module's own forward.
torch::Tensor linear(torch::nn::LinearImpl& l, const torch::Tensor& x) {
  const int64_t in = x.size(-1);
  if (x.numel() != in || c10::GradMode::is_enabled()) return l.forward(x);
  auto out_shape = x.sizes().vec();
  out_shape.back() = l.weight.size(0);
  auto v = x.reshape({in});
  auto y = l.bias.defined() ? torch::addmv(l.bias, l.weight, v) : torch::mv(l.weight, v);
  return y.view(out_shape);
}

torch::Tensor linear(const torch::nn::Linear& l, const torch::Tensor& x) { return linear(*l.ptr(), x); }

// A Sequential of Linear, GELU and Dropout modules (the block and fuse MLPs) through linear().
torch::Tensor mlp_forward(const torch::nn::Sequential& seq, torch::Tensor x) {
  for (const auto& m : seq->children()) {
    if (auto* l = m->as<torch::nn::Linear>()) {
      x = linear(*l, x);
    } else if (m->as<torch::nn::GELU>()) {
      x = torch::gelu(x);
    } else if (auto* d = m->as<torch::nn::Dropout>()) {
      x = d->forward(x);
    } else {
      throw Error(fmt::format("transformer: unexpected module {} in an MLP", m->name()));
    }
  }
  return x;
}

torch::Tensor sinusoid_table(int64_t length, int64_t dim) {
  // PE1d_sincos: float32 throughout, as the official code computes it.
  auto pe = torch::zeros({length, dim});
  auto position = torch::arange(0, length).unsqueeze(1).to(torch::kFloat);
  auto div_term = torch::exp(torch::arange(0, dim, 2, torch::kFloat) * (-(std::log(10000.0) / dim)));
  pe.index_put_({torch::indexing::Slice(), torch::indexing::Slice(0, torch::indexing::None, 2)},
                torch::sin(position * div_term));
  pe.index_put_({torch::indexing::Slice(), torch::indexing::Slice(1, torch::indexing::None, 2)},
                torch::cos(position * div_term));
  return pe.unsqueeze(1);
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Modules

PositionEmbeddingImpl::PositionEmbeddingImpl(int64_t length, int64_t dim) {
  embed = register_parameter("embed", sinusoid_table(length, dim), /*requires_grad=*/false);
}

CausalCrossConditionalSelfAttentionImpl::CausalCrossConditionalSelfAttentionImpl(
    int64_t embed_dim, int64_t block_size, int64_t n_head_, double dropout)
    : n_head(n_head_) {
  key = register_module("key", torch::nn::Linear(embed_dim, embed_dim));
  query = register_module("query", torch::nn::Linear(embed_dim, embed_dim));
  value = register_module("value", torch::nn::Linear(embed_dim, embed_dim));
  attn_drop = register_module("attn_drop", torch::nn::Dropout(dropout));
  resid_drop = register_module("resid_drop", torch::nn::Dropout(dropout));
  proj = register_module("proj", torch::nn::Linear(embed_dim, embed_dim));
  mask = register_buffer("mask", torch::ones({block_size, block_size}).tril().view({1, 1, block_size, block_size}));
  mask_ = register_buffer("mask_", torch::ones({block_size + 1, block_size + 1})
                                       .tril()
                                       .view({1, 1, block_size + 1, block_size + 1}));
}

torch::Tensor CausalCrossConditionalSelfAttentionImpl::forward(const torch::Tensor& x,
                                                               const torch::Tensor& additive_mask) {
  const int64_t B = x.size(0), T = x.size(1), C = x.size(2), hs = C / n_head;
  auto k = linear(key, x).view({B, T, n_head, hs}).transpose(1, 2);    // [B, H, T, hs]
  auto q = linear(query, x).view({B, T, n_head, hs}).transpose(1, 2);
  auto v = linear(value, x).view({B, T, n_head, hs}).transpose(1, 2);
  auto att = torch::matmul(q, k.transpose(-2, -1)) * (1.0 / std::sqrt(static_cast<double>(hs)));
  att = att + additive_mask;  // -inf where hidden: the same values as masked_fill
  att = torch::softmax(att, -1);
  att = attn_drop(att);
  auto y = torch::matmul(att, v).transpose(1, 2).contiguous().view({B, T, C});
  return resid_drop(linear(proj, y));
}

torch::Tensor CausalCrossConditionalSelfAttentionImpl::forward_row(const torch::Tensor& x,
                                                                   const torch::Tensor& additive_mask,
                                                                   int64_t row) {
  const int64_t B = x.size(0), T = x.size(1), C = x.size(2), hs = C / n_head;
  auto k = linear(key, x).view({B, T, n_head, hs}).transpose(1, 2);  // [B, H, T, hs]
  auto v = linear(value, x).view({B, T, n_head, hs}).transpose(1, 2);
  auto q = linear(query, x.narrow(1, row, 1)).view({B, 1, n_head, hs}).transpose(1, 2);  // [B, H, 1, hs]
  auto att = torch::matmul(q, k.transpose(-2, -1)) * (1.0 / std::sqrt(static_cast<double>(hs)));
  att = torch::softmax(att + additive_mask.narrow(2, row, 1), -1);
  auto y = torch::matmul(att, v).transpose(1, 2).contiguous().view({B, 1, C});
  return linear(proj, y);
}

torch::Tensor CausalCrossConditionalSelfAttentionImpl::forward_step(const torch::Tensor& x,
                                                                    torch::Tensor& k_cache,
                                                                    torch::Tensor& v_cache,
                                                                    int64_t pos) {
  const int64_t B = x.size(0), C = x.size(2), hs = C / n_head;
  k_cache.select(2, pos).copy_(linear(key, x).view({B, n_head, hs}));
  v_cache.select(2, pos).copy_(linear(value, x).view({B, n_head, hs}));
  auto q = linear(query, x).view({B, n_head, 1, hs});
  auto keys = k_cache.narrow(2, 0, pos + 1);  // [B, H, pos+1, hs]
  auto vals = v_cache.narrow(2, 0, pos + 1);
  auto att = torch::matmul(q, keys.transpose(-2, -1)) * (1.0 / std::sqrt(static_cast<double>(hs)));
  att = torch::softmax(att, -1);
  auto y = torch::matmul(att, vals).view({B, 1, C});
  return linear(proj, y);
}

BlockImpl::BlockImpl(int64_t embed_dim, int64_t block_size, int64_t n_head, double dropout,
                     int64_t fc_rate) {
  ln1 = register_module("ln1", torch::nn::LayerNorm(torch::nn::LayerNormOptions({embed_dim}).eps(1e-5)));
  ln2 = register_module("ln2", torch::nn::LayerNorm(torch::nn::LayerNormOptions({embed_dim}).eps(1e-5)));
  attn = register_module("attn", CausalCrossConditionalSelfAttention(embed_dim, block_size, n_head, dropout));
  mlp = register_module("mlp", torch::nn::Sequential(torch::nn::Linear(embed_dim, fc_rate * embed_dim),
                                                     torch::nn::GELU(),
                                                     torch::nn::Linear(fc_rate * embed_dim, embed_dim),
                                                     torch::nn::Dropout(dropout)));
}

torch::Tensor BlockImpl::forward(const torch::Tensor& x_in, const torch::Tensor& additive_mask) {
  auto x = x_in + attn(ln1(x_in), additive_mask);
  return x + mlp_forward(mlp, ln2(x));
}

torch::Tensor BlockImpl::forward_row(const torch::Tensor& x_in, const torch::Tensor& additive_mask, int64_t row) {
  auto x = x_in.narrow(1, row, 1) + attn->forward_row(ln1(x_in), additive_mask, row);
  return x + mlp_forward(mlp, ln2(x));
}

torch::Tensor BlockImpl::forward_step(const torch::Tensor& x_in, torch::Tensor& k_cache,
                                      torch::Tensor& v_cache, int64_t pos) {
  auto x = x_in + attn->forward_step(ln1(x_in), k_cache, v_cache, pos);
  return x + mlp_forward(mlp, ln2(x));
}

FuseModuleImpl::FuseModuleImpl(int64_t in_features, int64_t out_features, int64_t num_mlp_layers,
                               double alpha_)
    : alpha(alpha_) {
  torch::nn::Sequential seq;
  const int64_t hidden = (in_features + out_features) / 2;
  seq->push_back(torch::nn::Linear(in_features, hidden));
  seq->push_back(torch::nn::GELU());
  for (int64_t i = 0; i < num_mlp_layers - 1; ++i) {
    seq->push_back(torch::nn::Linear(i == 0 ? hidden : out_features, out_features));
    seq->push_back(torch::nn::GELU());
  }
  mlp = register_module("mlp", seq);
}

torch::Tensor FuseModuleImpl::forward(const torch::Tensor& x, const torch::Tensor& y) {
  auto m = mlp_forward(mlp, y);
  return alpha == 1.0 ? x + m : x + alpha * m;
}

BipoTransformerImpl::BipoTransformerImpl(const TransformerConfig& c) : config_(c) {
  c.validate();
  const auto& names = part_names();
  const int64_t C = c.embed_dim;
  blocks.resize(kNumParts);
  ln.resize(kNumParts);
  fuse.resize(kNumParts);
  // Registration order = the official state_dict order (§3.8).
  for (int p = 0; p < kNumParts; ++p) {
    const auto& n = names[p];
    tok_emb.push_back(register_module(n + "_tok_emb", torch::nn::Embedding(kNumInputIds, C)));
    cond_emb.push_back(register_module(n + "_cond_emb", torch::nn::Linear(c.clip_dim, C)));
    pos_embed_1.push_back(register_module(n + "_pos_embed_1", PositionEmbedding(c.block_size, C)));
    pos_embed_2.push_back(register_module(n + "_pos_embed_2", PositionEmbedding(c.block_size + 1, C)));
    for (int64_t i = 0; i < c.num_layers; ++i) {
      blocks[p].push_back(register_module(fmt::format("{}_block_{}", n, i),
                                          Block(C, c.block_size, c.n_head, c.dropout, c.fc_rate)));
      if (c.use_fuse && i != 0) {
        ln[p].push_back(register_module(fmt::format("{}_ln_{}", n, i),
                                        torch::nn::LayerNorm(torch::nn::LayerNormOptions({C}).eps(1e-5))));
        fuse[p].push_back(register_module(fmt::format("{}_fuse_{}", n, i),
                                          FuseModule(c.fuse_in(), C, c.num_mlp_layers, c.alpha)));
      } else {
        ln[p].push_back(nullptr);
        fuse[p].push_back(nullptr);
      }
    }
    ln_f.push_back(register_module(n + "_ln_f", torch::nn::LayerNorm(torch::nn::LayerNormOptions({C}).eps(1e-5))));
    head.push_back(register_module(n + "_head", torch::nn::Linear(torch::nn::LinearOptions(C, kNumClasses).bias(false))));
  }
  // The official _init_weights: N(0, 0.02) Linear/Embedding weights, zero biases, LN (1, 0).
  torch::NoGradGuard ng;
  for (auto& m : modules(/*include_self=*/false)) {
    if (auto* l = m->as<torch::nn::Linear>()) {
      l->weight.normal_(0.0, 0.02);
      if (l->bias.defined()) l->bias.zero_();
    } else if (auto* e = m->as<torch::nn::Embedding>()) {
      e->weight.normal_(0.0, 0.02);
    } else if (auto* lnm = m->as<torch::nn::LayerNorm>()) {
      lnm->weight.fill_(1.0);
      lnm->bias.zero_();
    }
  }
}

void BipoTransformerImpl::check_inputs(const torch::Tensor& ids, const torch::Tensor& clip, bool bi) const {
  if (ids.dim() != 3 || ids.size(1) != kNumParts)
    throw Error(fmt::format("transformer: ids must be [B, 6, t], got {}", shape_of(ids)));
  if (ids.scalar_type() != torch::kLong)
    throw Error(fmt::format("transformer: ids must be int64, got {}", c10::toString(ids.scalar_type())));
  if (clip.dim() != 2 || clip.size(0) != ids.size(0) || clip.size(1) != config_.clip_dim)
    throw Error(fmt::format("transformer: condition must be [{}, {}], got {}", ids.size(0),
                            config_.clip_dim, shape_of(clip)));
  const int64_t t = ids.size(2);
  if (t > config_.max_tokens() || (bi && t < 1))
    throw Error(fmt::format("transformer: {} ids per part must be in [{}, {}], got {}",
                            bi ? "bidirectional" : "AR", bi ? 1 : 0, config_.max_tokens(), t));
  if (ids.numel() > 0) {
    const int64_t lo = ids.min().item<int64_t>(), hi = ids.max().item<int64_t>();
    if (lo < 0 || hi >= kNumInputIds)
      throw Error(fmt::format("transformer: token ids must be in [0, {}], got [{}, {}]",
                              kNumInputIds - 1, lo, hi));
  }
}

std::vector<bool> BipoTransformerImpl::draw_occlusion(const ForwardOptions& opt) {
  // keep[(i * 6 + p) * 6 + q]: layer i, receiving part p, source part q. One torch.rand(1) per
  // (i >= 1, p, q != p) in the official loop order; skipped at prob 0 (§5: "> 0" then always holds
  // up to 2^-24).
  const int64_t L = config_.num_layers;
  std::vector<bool> keep(L * kNumParts * kNumParts, true);
  if (opt.occlusion_prob <= 0.0 || !config_.use_fuse) return keep;
  for (int64_t i = 1; i < L; ++i)
    for (int p = 0; p < kNumParts; ++p)
      for (int q = 0; q < kNumParts; ++q) {
        if (q == p) continue;
        const float u = opt.generator ? torch::rand({1}, *opt.generator).item<float>()
                                      : torch::rand({1}).item<float>();
        keep[(i * kNumParts + p) * kNumParts + q] = u > opt.occlusion_prob;
      }
  return keep;
}

void BipoTransformerImpl::run_layers(std::vector<torch::Tensor>& h,
                                     const std::vector<torch::Tensor>& masks,
                                     const ForwardOptions& opt, int64_t last_row) {
  const auto keep = draw_occlusion(opt);
  const int64_t L = config_.num_layers;
  // Every part reads the values from before this layer (§3.4); the LayerNorm output replaces
  // the residual stream from layer 1 on. z holds this layer's inputs, z_next the next layer's,
  // which each part computes at the end of its task, so that a layer is one parallel job.
  std::vector<torch::Tensor> z = h, z_next(kNumParts);
  for (int64_t i = 0; i < L; ++i) {
    const bool fused = config_.use_fuse && i != 0;
    const bool fused_next = config_.use_fuse && i + 1 < L;
    for_each_part([&](int p) {
      auto x = z[p];
      if (fused) {
        std::vector<torch::Tensor> others;
        others.reserve(kNumParts - 1);
        for (int q = 0; q < kNumParts; ++q) {
          if (q == p) continue;
          others.push_back(keep[(i * kNumParts + p) * kNumParts + q] ? z[q] : torch::zeros_like(z[q]));
        }
        x = fuse[p][i]->forward(x, torch::cat(others, 2));
      }
      if (i + 1 == L && last_row >= 0) {
        h[p] = blocks[p][i]->forward_row(x, masks[p], last_row);  // [B, 1, C]
      } else {
        h[p] = blocks[p][i]->forward(x, masks[p]);
      }
      if (i + 1 < L) z_next[p] = fused_next ? ln[p][i + 1]->forward(h[p]) : h[p];
    });
    std::swap(z, z_next);
  }
}

void BipoTransformerImpl::for_each_part(const std::function<void(int)>& f) const {
  // Inference runs the parts on the part pool (bipo/threads.h); training keeps one thread, in
  // part order, for autograd and for the occlusion draws' order.
  if (c10::GradMode::is_enabled()) {
    for (int p = 0; p < kNumParts; ++p) f(p);
  } else {
    parallel_parts(kNumParts, f);
  }
}

std::vector<torch::Tensor> BipoTransformerImpl::forward_ar(const torch::Tensor& ids,
                                                           const torch::Tensor& clip,
                                                           const ForwardOptions& opt) {
  check_inputs(ids, clip, false);
  const int64_t t = ids.size(2);
  std::vector<torch::Tensor> h(kNumParts), masks(kNumParts);
  auto mask = additive(causal_visibility(t + 1).unsqueeze(0));  // [1, 1, t+1, t+1]
  for (int p = 0; p < kNumParts; ++p) {
    auto e = cond_emb[p]->forward(clip).unsqueeze(1);  // [B, 1, C]
    if (t > 0) e = torch::cat({e, tok_emb[p]->forward(ids.select(1, p))}, 1);
    h[p] = e + pos_embed_1[p]->embed.narrow(0, 0, t + 1).squeeze(1);
    masks[p] = mask;
  }
  run_layers(h, masks, opt);
  std::vector<torch::Tensor> logits(kNumParts);
  for_each_part([&](int p) { logits[p] = linear(head[p], ln_f[p]->forward(h[p])); });
  return logits;
}

std::vector<torch::Tensor> BipoTransformerImpl::forward_bi(const torch::Tensor& ids,
                                                           const torch::Tensor& clip,
                                                           const torch::Tensor& visible,
                                                           const ForwardOptions& opt) {
  check_inputs(ids, clip, true);
  const int64_t B = ids.size(0), t = ids.size(2);
  if (visible.defined() && (visible.sizes() != ids.sizes()))
    throw Error(fmt::format("transformer: visibility must be {}, got {}", shape_of(ids), shape_of(visible)));
  if (opt.only_position >= t + 2)
    throw Error(fmt::format("transformer: only_position {} is outside the {} positions", opt.only_position, t + 2));
  std::vector<torch::Tensor> h(kNumParts), masks(kNumParts);
  auto one = torch::ones({B, 1}, torch::kBool);
  for (int p = 0; p < kNumParts; ++p) {
    auto pid = ids.select(1, p);  // [B, t]
    auto a = visible.defined() ? torch::cat({one, visible.select(1, p).to(torch::kBool), one}, 1)
                               : bidirectional_sequence_visibility(pid);
    masks[p] = additive(hybrid_visibility(a));
    auto seq = torch::cat({pid, appended_ids(pid).unsqueeze(1)}, 1);  // [B, t+1]
    auto e = torch::cat({cond_emb[p]->forward(clip).unsqueeze(1), tok_emb[p]->forward(seq)}, 1);
    h[p] = e + pos_embed_2[p]->embed.narrow(0, 0, t + 2).squeeze(1);
  }
  // With only_position, the last layer computes that row alone (its keys and values still
  // come from every row), and the head reads it.
  if (raw_inference && opt.occlusion_prob <= 0.0 && raw_usable()) return raw_bi_layers(h, masks, opt.only_position);
  run_layers(h, masks, opt, opt.only_position);
  std::vector<torch::Tensor> logits(kNumParts);
  for_each_part([&](int p) { logits[p] = linear(head[p], ln_f[p]->forward(h[p])); });
  return logits;
}

torch::Tensor BipoTransformerImpl::condition_embeddings(const torch::Tensor& clip) {
  if (clip.dim() != 2 || clip.size(1) != config_.clip_dim)
    throw Error(fmt::format("transformer: condition must be [B, {}], got {}", config_.clip_dim, shape_of(clip)));
  std::vector<torch::Tensor> e;
  for (int p = 0; p < kNumParts; ++p) e.push_back(cond_emb[p]->forward(clip));
  return torch::stack(e, 1);
}

KvCache BipoTransformerImpl::make_cache(int64_t batch, bool raw) const {
  KvCache c;
  if (raw) c.work = make_step_workspace(batch);
  c.batch = batch;
  const int64_t hs = config_.embed_dim / config_.n_head;
  for (int64_t i = 0; i < config_.num_layers * kNumParts; ++i) {
    c.k.push_back(torch::empty({batch, config_.n_head, config_.block_size, hs}));
    c.v.push_back(torch::empty({batch, config_.n_head, config_.block_size, hs}));
  }
  return c;
}

std::vector<torch::Tensor> BipoTransformerImpl::step(KvCache& cache, const torch::Tensor& cond,
                                                     const torch::Tensor& last_ids) {
  const int64_t pos = cache.length, B = cache.batch;
  if (pos >= config_.block_size)
    throw Error(fmt::format("transformer: the KV cache is full ({} positions)", config_.block_size));
  if (cond.dim() != 3 || cond.size(0) != B || cond.size(1) != kNumParts || cond.size(2) != config_.embed_dim)
    throw Error(fmt::format("transformer: cached condition must be [{}, 6, {}], got {}", B,
                            config_.embed_dim, shape_of(cond)));
  if (pos > 0 && (last_ids.dim() != 2 || last_ids.size(0) != B || last_ids.size(1) != kNumParts))
    throw Error(fmt::format("transformer: step ids must be [{}, 6], got {}", B, shape_of(last_ids)));
  if (cache.work && !c10::GradMode::is_enabled()) return raw_step(cache, cond, last_ids);
  std::vector<torch::Tensor> h(kNumParts), z(kNumParts), z_next(kNumParts);
  for (int p = 0; p < kNumParts; ++p) {
    auto e = pos == 0 ? cond.select(1, p) : tok_emb[p]->forward(last_ids.select(1, p));  // [B, C]
    h[p] = (e + pos_embed_1[p]->embed.select(0, pos)).unsqueeze(1);                    // [B, 1, C]
  }
  const int64_t L = config_.num_layers;
  z = h;
  std::vector<torch::Tensor> logits(kNumParts);
  for (int64_t i = 0; i < L; ++i) {
    const bool fused = config_.use_fuse && i != 0;
    const bool fused_next = config_.use_fuse && i + 1 < L;
    for_each_part([&](int p) {
      auto x = z[p];
      if (fused) {
        std::vector<torch::Tensor> others;
        others.reserve(kNumParts - 1);
        for (int q = 0; q < kNumParts; ++q)
          if (q != p) others.push_back(z[q]);
        x = fuse[p][i]->forward(x, torch::cat(others, 2));
      }
      const int64_t ci = i * kNumParts + p;
      h[p] = blocks[p][i]->forward_step(x, cache.k[ci], cache.v[ci], pos);
      if (i + 1 < L) {
        z_next[p] = fused_next ? ln[p][i + 1]->forward(h[p]) : h[p];
      } else {
        logits[p] = linear(head[p], ln_f[p]->forward(h[p].squeeze(1)));
      }
    });
    std::swap(z, z_next);
  }
  cache.length = pos + 1;
  return logits;
}

// ---------------------------------------------------------------------------------------------
// Checkpoints

namespace {

TransformerConfig infer_config(const StateDict& sd, const std::string& path, int64_t n_head) {
  auto need = [&](const std::string& k) -> const torch::Tensor& {
    auto it = sd.find(k);
    if (it == sd.end()) throw Error(fmt::format("'{}': not a BiPO transformer: no key '{}'", path, k));
    return it->second;
  };
  TransformerConfig c;
  c.embed_dim = need("Root_tok_emb.weight").size(1);
  c.clip_dim = need("Root_cond_emb.weight").size(1);
  c.block_size = need("Root_pos_embed_1.embed").size(0);
  c.fc_rate = need("Root_block_0.mlp.0.weight").size(0) / c.embed_dim;
  int64_t L = 0;
  while (sd.count(fmt::format("Root_block_{}.ln1.weight", L))) ++L;
  c.num_layers = L;
  c.use_fuse = sd.count("Root_ln_1.weight") > 0 || L == 1;
  int64_t m = 0;
  while (sd.count(fmt::format("Root_fuse_1.mlp.{}.weight", 2 * m))) ++m;
  if (c.use_fuse && L > 1) c.num_mlp_layers = m;
  if (n_head > 0) {
    c.n_head = n_head;
  } else if (c.embed_dim == 256) {
    c.n_head = 16;  // the released configuration
  } else {
    throw Error(fmt::format("'{}': the number of attention heads cannot be read from an official "
                            "checkpoint with embed dim {}; give it explicitly", path, c.embed_dim));
  }
  return c;
}

}  // namespace

BipoTransformer load_transformer(const std::string& path, int64_t n_head) {
  try {
    TransformerConfig cfg;
    StateDict sd;
    const bool st = path.size() >= 12 && path.substr(path.size() - 12) == ".safetensors";
    if (st) {
      auto nt = read_safetensors(path);
      sd = std::move(nt.tensors);
      auto it = nt.metadata.find("config");
      if (it != nt.metadata.end()) {
        cfg = TransformerConfig::from_json(it->second);
        if (n_head > 0) cfg.n_head = n_head;
      } else {
        cfg = infer_config(sd, path, n_head);
      }
      if (auto f = nt.metadata.find("format"); f != nt.metadata.end() && f->second == "bipo-transformer") {
        auto v = nt.metadata.find("version");
        if (v == nt.metadata.end() || v->second != "1")
          throw Error(fmt::format("Unsupported transformer checkpoint version {}.",
                                  v == nt.metadata.end() ? "(none)" : v->second));
      }
    } else {
      sd = read_torch_checkpoint(path, "trans");
      cfg = infer_config(sd, path, n_head);
    }
    cfg.validate();
    BipoTransformer model(cfg);
    load_into(*model, sd, fmt::format("'{}'", path));
    model->eval();
    return model;
  } catch (const Error& e) {
    throw Error(fmt::format("loading transformer '{}': {}", path, e.what()));
  }
}

void save_transformer(const std::string& path, BipoTransformer& model,
                      const std::map<std::string, std::string>& extra_metadata) {
  auto meta = extra_metadata;
  meta["format"] = "bipo-transformer";
  meta["version"] = "1";
  meta["config"] = model->config().to_json();
  write_safetensors(path, module_state(*model), meta);
}

}  // namespace bipo

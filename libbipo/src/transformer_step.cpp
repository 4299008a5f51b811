// The KV-cached AR step of inference on raw buffers: one dense_forward call (bipo/dense.h:
// an AVX2 kernel, else BLAS) per Linear layer, LayerNorm, softmax and the residual adds as plain loops,
// every buffer allocated once per cache (KvCache::work). A step of the torch path ran about 55
// operator calls per part and layer, about 5 us each here, which was a third of the step at
// the paper size; this path makes 8 dense calls and 4 GELU calls per part and layer instead.
// Spec: shared/reference/bipo-model.md §3; the torch path in transformer.cpp is the reference
// (tests/bipo/threads_test.cpp and the parity tests compare them).
#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <mutex>

#include "bipo/dense.h"
#include "bipo/error.h"
#include "bipo/threads.h"
#include "bipo/transformer.h"

namespace bipo {

namespace {

// LayerNorm over the last dim (eps 1e-5, biased variance), as torch computes it in float.
void layer_norm(const float* x, const float* g, const float* beta, float* y, int rows, int C) {
  for (int r = 0; r < rows; ++r) {
    const float* xr = x + static_cast<size_t>(r) * C;
    float* yr = y + static_cast<size_t>(r) * C;
    double mean = 0.0;
    for (int c = 0; c < C; ++c) mean += xr[c];
    mean /= C;
    double var = 0.0;
    for (int c = 0; c < C; ++c) {
      const double d = xr[c] - mean;
      var += d * d;
    }
    var /= C;
    const float rstd = static_cast<float>(1.0 / std::sqrt(var + 1e-5));
    const float m = static_cast<float>(mean);
    for (int c = 0; c < C; ++c) yr[c] = (xr[c] - m) * rstd * g[c] + beta[c];
  }
}

struct LinearW {
  const float* w = nullptr;
  const float* b = nullptr;
  int in = 0, out = 0;
};

struct NormW {
  const float* g = nullptr;
  const float* b = nullptr;
};

LinearW linear_of(const torch::nn::LinearImpl& l) {
  LinearW r;
  r.w = l.weight.data_ptr<float>();
  r.b = l.bias.defined() ? l.bias.data_ptr<float>() : nullptr;
  r.out = static_cast<int>(l.weight.size(0));
  r.in = static_cast<int>(l.weight.size(1));
  return r;
}

NormW norm_of(const torch::nn::LayerNormImpl& l) { return {l.weight.data_ptr<float>(), l.bias.data_ptr<float>()}; }

bool usable(const torch::Tensor& t) {
  return !t.defined() || (t.device().is_cpu() && t.scalar_type() == torch::kFloat && t.is_contiguous());
}

// The fuse of a layer for part p: x += alpha * MLP(the other parts' z, concatenated), GELU
// after every Linear. z[q] [rows, C] for every part; the MLP ping-pongs between two flat
// buffers, each viewed as [rows, out] (contiguous).
void fuse_add(const std::array<const float*, kNumParts>& z, int p, int rows, int C, const std::vector<LinearW>& mlp,
              const torch::Tensor& fuse_in, const torch::Tensor& buf_a, const torch::Tensor& buf_b, float alpha,
              float* x) {
  float* in = fuse_in.data_ptr<float>();
  const int n_in = (kNumParts - 1) * C;
  int off = 0;
  for (int q = 0; q < kNumParts; ++q) {
    if (q == p) continue;
    for (int r = 0; r < rows; ++r)
      std::memcpy(in + static_cast<size_t>(r) * n_in + off, z[static_cast<size_t>(q)] + static_cast<size_t>(r) * C,
                  sizeof(float) * C);
    off += C;
  }
  torch::Tensor cur = fuse_in;
  for (size_t j = 0; j < mlp.size(); ++j) {
    const auto& lw = mlp[j];
    auto out = (j % 2 == 0 ? buf_a : buf_b).narrow(0, 0, int64_t{rows} * lw.out).view({rows, lw.out});
    dense_forward(lw.w, lw.b, cur.data_ptr<float>(), out.data_ptr<float>(), rows, lw.in, lw.out);
    at::gelu_out(out, out);
    cur = out;
  }
  const float* m = cur.data_ptr<float>();
  for (int e = 0; e < rows * C; ++e) x[e] += alpha * m[e];
}

}  // namespace

struct StepWorkspace {
  int64_t batch = 0;
  // Per part: the residual stream h, this layer's input z and the next layer's, and scratch.
  struct Part {
    torch::Tensor h, z, z_next, x, a, q, k, v, y, hidden, fuse_in, fuse_a, fuse_b, t;
    std::vector<float> score;  // attention weights of one head
  };
  std::vector<Part> parts;
  // Weights, [part][layer].
  struct Layer {
    NormW ln;              // ln[p][i] (fused layers only)
    std::vector<LinearW> fuse;  // fuse MLP: Linear, GELU pairs
    NormW ln1, ln2;
    LinearW key, query, value, proj, fc1, fc2;
  };
  std::vector<std::vector<Layer>> layers;
  std::vector<NormW> ln_f;
  std::vector<LinearW> head;
};

bool BipoTransformerImpl::raw_usable() const {
  if (!dense_blas_available() || c10::GradMode::is_enabled()) return false;
  for (const auto& p : parameters())
    if (!usable(p)) return false;
  return true;
}

std::shared_ptr<StepWorkspace> BipoTransformerImpl::make_step_workspace(int64_t batch) const {
  if (!dense_blas_available()) return nullptr;
  for (const auto& p : parameters())
    if (!usable(p)) return nullptr;
  const auto& c = config_;
  const int64_t C = c.embed_dim, B = batch;
  auto ws = std::make_shared<StepWorkspace>();
  ws->batch = B;
  if (!collect_weights(*ws)) return nullptr;
  auto buf = [&](int64_t n) { return torch::empty({B, n}); };
  ws->parts.resize(kNumParts);
  for (auto& p : ws->parts) {
    p.h = buf(C), p.z = buf(C), p.z_next = buf(C), p.x = buf(C), p.a = buf(C);
    p.q = buf(C), p.k = buf(C), p.v = buf(C), p.y = buf(C), p.t = buf(C);
    p.hidden = buf(c.fc_rate * C);
    p.fuse_in = buf(c.fuse_in());
    p.fuse_a = torch::empty({B * std::max(c.fuse_hidden(), C)});
    p.fuse_b = torch::empty({B * std::max(c.fuse_hidden(), C)});
    p.score.resize(static_cast<size_t>(c.block_size));
  }
  return ws;
}

bool BipoTransformerImpl::collect_weights(StepWorkspace& w) const {
  const auto& c = config_;
  w.layers.assign(kNumParts, {});
  w.ln_f.clear();
  w.head.clear();
  for (int p = 0; p < kNumParts; ++p) {
    for (int64_t i = 0; i < c.num_layers; ++i) {
      StepWorkspace::Layer L;
      if (c.use_fuse && i != 0) {
        L.ln = norm_of(*ln[p][i]);
        for (const auto& m : fuse[p][i]->mlp->children())
          if (const auto* lin = m->as<torch::nn::Linear>()) L.fuse.push_back(linear_of(*lin));
      }
      const auto& blk = *blocks[p][i];
      L.ln1 = norm_of(*blk.ln1);
      L.ln2 = norm_of(*blk.ln2);
      L.key = linear_of(*blk.attn->key);
      L.query = linear_of(*blk.attn->query);
      L.value = linear_of(*blk.attn->value);
      L.proj = linear_of(*blk.attn->proj);
      const auto mods = blk.mlp->children();
      if (mods.size() < 3) return false;
      const auto* fc1 = mods[0]->as<torch::nn::Linear>();
      const auto* fc2 = mods[2]->as<torch::nn::Linear>();
      if (!fc1 || !fc2) return false;
      L.fc1 = linear_of(*fc1);
      L.fc2 = linear_of(*fc2);
      w.layers[static_cast<size_t>(p)].push_back(std::move(L));
    }
    w.ln_f.push_back(norm_of(*ln_f[p]));
    w.head.push_back(linear_of(*head[p]));
  }
  return true;
}

std::vector<torch::Tensor> BipoTransformerImpl::raw_step(KvCache& cache, const torch::Tensor& cond,
                                                         const torch::Tensor& last_ids) {
  auto& ws = *cache.work;
  const auto& c = config_;
  const int64_t pos = cache.length, B = cache.batch, L = c.num_layers;
  if (ws.batch != B) throw Error(fmt::format("transformer: step workspace for batch {}, cache of batch {}", ws.batch, B));
  const int C = static_cast<int>(c.embed_dim), H = static_cast<int>(c.n_head), hs = C / H;
  const int rows = static_cast<int>(B), T = static_cast<int>(c.block_size);
  const float scale = static_cast<float>(1.0 / std::sqrt(static_cast<double>(hs)));
  const float alpha = static_cast<float>(c.alpha);
  // Embeddings: the condition at position 0, else the token embedding of last_ids.
  for (int p = 0; p < kNumParts; ++p) {
    auto& P = ws.parts[static_cast<size_t>(p)];
    auto e = pos == 0 ? cond.select(1, p) : tok_emb[p]->forward(last_ids.select(1, p));  // [B, C]
    P.h.copy_(e + pos_embed_1[p]->embed.select(0, pos));
    P.z.copy_(P.h);
  }
  std::vector<torch::Tensor> logits(kNumParts);
  for (int64_t i = 0; i < L; ++i) {
    const bool fused = c.use_fuse && i != 0;
    const bool fused_next = c.use_fuse && i + 1 < L;
    parallel_parts(kNumParts, [&](int p) {
      auto& P = ws.parts[static_cast<size_t>(p)];
      const auto& W = ws.layers[static_cast<size_t>(p)][static_cast<size_t>(i)];
      float* x = P.x.data_ptr<float>();
      const float* z = P.z.data_ptr<float>();
      std::memcpy(x, z, sizeof(float) * rows * C);
      if (fused) {
        std::array<const float*, kNumParts> zs{};
        for (int q = 0; q < kNumParts; ++q) zs[static_cast<size_t>(q)] = ws.parts[static_cast<size_t>(q)].z.data_ptr<float>();
        fuse_add(zs, p, rows, C, W.fuse, P.fuse_in, P.fuse_a, P.fuse_b, alpha, x);
      }
      // Attention over the cache: rows 0..pos of part p, layer i.
      float* a = P.a.data_ptr<float>();
      layer_norm(x, W.ln1.g, W.ln1.b, a, rows, C);
      float* q = P.q.data_ptr<float>();
      float* k = P.k.data_ptr<float>();
      float* v = P.v.data_ptr<float>();
      dense_forward(W.key.w, W.key.b, a, k, rows, C, C);
      dense_forward(W.query.w, W.query.b, a, q, rows, C, C);
      dense_forward(W.value.w, W.value.b, a, v, rows, C, C);
      const int64_t ci = i * kNumParts + p;
      float* kc = cache.k[static_cast<size_t>(ci)].data_ptr<float>();
      float* vc = cache.v[static_cast<size_t>(ci)].data_ptr<float>();
      float* y = P.y.data_ptr<float>();
      float* score = P.score.data();
      for (int b = 0; b < rows; ++b) {
        for (int h = 0; h < H; ++h) {
          float* kb = kc + ((static_cast<size_t>(b) * H + h) * T) * hs;
          float* vb = vc + ((static_cast<size_t>(b) * H + h) * T) * hs;
          std::memcpy(kb + pos * hs, k + static_cast<size_t>(b) * C + h * hs, sizeof(float) * hs);
          std::memcpy(vb + pos * hs, v + static_cast<size_t>(b) * C + h * hs, sizeof(float) * hs);
          const float* qh = q + static_cast<size_t>(b) * C + h * hs;
          float mx = -std::numeric_limits<float>::infinity();
          for (int64_t j = 0; j <= pos; ++j) {
            float s = 0.0f;
            for (int d = 0; d < hs; ++d) s += qh[d] * kb[j * hs + d];
            score[j] = s * scale;
            mx = std::max(mx, score[j]);
          }
          float sum = 0.0f;
          for (int64_t j = 0; j <= pos; ++j) {
            score[j] = std::exp(score[j] - mx);
            sum += score[j];
          }
          float* yh = y + static_cast<size_t>(b) * C + h * hs;
          std::fill(yh, yh + hs, 0.0f);
          for (int64_t j = 0; j <= pos; ++j) {
            const float w = score[j] / sum;
            for (int d = 0; d < hs; ++d) yh[d] += w * vb[j * hs + d];
          }
        }
      }
      float* t = P.t.data_ptr<float>();
      dense_forward(W.proj.w, W.proj.b, y, t, rows, C, C);
      for (int e = 0; e < rows * C; ++e) x[e] += t[e];
      // MLP.
      layer_norm(x, W.ln2.g, W.ln2.b, a, rows, C);
      float* hid = P.hidden.data_ptr<float>();
      const int F = W.fc1.out;
      dense_forward(W.fc1.w, W.fc1.b, a, hid, rows, C, F);
      at::gelu_out(P.hidden, P.hidden);
      dense_forward(W.fc2.w, W.fc2.b, hid, t, rows, F, C);
      float* hp = P.h.data_ptr<float>();
      for (int e = 0; e < rows * C; ++e) hp[e] = x[e] + t[e];
      if (i + 1 < L) {
        float* zn = P.z_next.data_ptr<float>();
        if (fused_next) {
          const auto& next = ws.layers[static_cast<size_t>(p)][static_cast<size_t>(i + 1)].ln;
          layer_norm(hp, next.g, next.b, zn, rows, C);
        } else {
          std::memcpy(zn, hp, sizeof(float) * rows * C);
        }
      } else {
        layer_norm(hp, ws.ln_f[static_cast<size_t>(p)].g, ws.ln_f[static_cast<size_t>(p)].b, a, rows, C);
        const auto& hw = ws.head[static_cast<size_t>(p)];
        auto out = torch::empty({B, kNumClasses});
        dense_forward(hw.w, hw.b, a, out.data_ptr<float>(), rows, C, hw.out);
        logits[static_cast<size_t>(p)] = out;
      }
    });
    for (auto& P : ws.parts) std::swap(P.z, P.z_next);
  }
  cache.length = pos + 1;
  return logits;
}

}  // namespace bipo

namespace bipo {

namespace {

// softmax over each of `rows` rows of n scores, after adding the additive mask rows.
void masked_softmax(float* s, const float* mask, int rows, int n) {
  for (int i = 0; i < rows; ++i) {
    float* r = s + static_cast<size_t>(i) * n;
    const float* m = mask + static_cast<size_t>(i) * n;
    float mx = -std::numeric_limits<float>::infinity();
    for (int j = 0; j < n; ++j) {
      r[j] += m[j];
      mx = std::max(mx, r[j]);
    }
    float sum = 0.0f;
    for (int j = 0; j < n; ++j) {
      r[j] = std::exp(r[j] - mx);
      sum += r[j];
    }
    const float inv = 1.0f / sum;
    for (int j = 0; j < n; ++j) r[j] *= inv;
  }
}

// Multi-head attention of nq query rows (q, row stride ldq) over the T key/value rows (row
// stride C) of one sequence; mask [nq, T] additive; y [nq, C] (row stride ldy).
void attend(const float* q, int ldq, const float* k, const float* v, const float* mask, float* y, int ldy, int nq,
            int T, int C, int H, float scale, float* scores) {
  const BlasSgemm gemm = blas_sgemm();
  const int hs = C / H;
  const float one = 1.0f, zero = 0.0f;
  for (int h = 0; h < H; ++h) {
    // scores [nq, T] row-major = column-major [T, nq] = K_h Q_h^T.
    gemm("T", "N", &T, &nq, &hs, &scale, k + h * hs, &C, q + h * hs, &ldq, &zero, scores, &T);
    masked_softmax(scores, mask, nq, T);
    // y_h [nq, hs] row-major = column-major [hs, nq] = V_h^T(col) P^T.
    gemm("N", "N", &hs, &nq, &T, &one, v + h * hs, &C, scores, &T, &zero, y + h * hs, &ldy);
  }
}

}  // namespace

struct BiWorkspace {
  int64_t rows = 0;  // B * T2
  struct Part {
    torch::Tensor h, z, z_next, x, a, q, k, v, y, t, hidden, fuse_in, fuse_a, fuse_b, scores;
  };
  std::vector<Part> parts;
  StepWorkspace weights;
};

std::vector<torch::Tensor> BipoTransformerImpl::raw_bi_layers(const std::vector<torch::Tensor>& h_in,
                                                              const std::vector<torch::Tensor>& masks,
                                                              int64_t last_row) {
  const auto& c = config_;
  const int64_t B = h_in[0].size(0), T2 = h_in[0].size(1), R = B * T2, L = c.num_layers;
  const int C = static_cast<int>(c.embed_dim), H = static_cast<int>(c.n_head);
  const int rows = static_cast<int>(R), T = static_cast<int>(T2);
  const float scale = static_cast<float>(1.0 / std::sqrt(static_cast<double>(C / H)));
  const float alpha = static_cast<float>(c.alpha);
  std::lock_guard<std::mutex> lock(bi_mutex_);
  if (!bi_work_ || bi_work_->rows != R) {
    auto w = std::make_shared<BiWorkspace>();
    w->rows = R;
    const int64_t F = c.fc_rate * c.embed_dim, M = std::max(c.fuse_hidden(), c.embed_dim);
    w->parts.resize(kNumParts);
    for (auto& P : w->parts) {
      for (auto* t : {&P.h, &P.z, &P.z_next, &P.x, &P.a, &P.q, &P.k, &P.v, &P.y, &P.t}) *t = torch::empty({R, c.embed_dim});
      P.hidden = torch::empty({R, F});
      P.fuse_in = torch::empty({R, c.fuse_in()});
      P.fuse_a = torch::empty({R * M});
      P.fuse_b = torch::empty({R * M});
      P.scores = torch::empty({T2 * T2});
    }
    bi_work_ = w;
  }
  auto& ws = *bi_work_;
  // The weights' addresses are read at every pass: cheap, and never stale.
  if (!collect_weights(ws.weights)) throw Error("transformer: unexpected module layout for the raw pass");
  for (int p = 0; p < kNumParts; ++p) {
    auto& P = ws.parts[static_cast<size_t>(p)];
    P.h.copy_(h_in[static_cast<size_t>(p)].reshape({R, C}));
    P.z.copy_(P.h);
  }
  const bool one_row = last_row >= 0;
  std::vector<torch::Tensor> out(kNumParts);
  for (int64_t i = 0; i < L; ++i) {
    const bool fused = c.use_fuse && i != 0;
    const bool fused_next = c.use_fuse && i + 1 < L;
    const bool last = i + 1 == L;
    parallel_parts(kNumParts, [&](int p) {
      auto& P = ws.parts[static_cast<size_t>(p)];
      const auto& W = ws.weights.layers[static_cast<size_t>(p)][static_cast<size_t>(i)];
      float* x = P.x.data_ptr<float>();
      std::memcpy(x, P.z.data_ptr<float>(), sizeof(float) * rows * C);
      if (fused) {
        std::array<const float*, kNumParts> zs{};
        for (int q = 0; q < kNumParts; ++q) zs[static_cast<size_t>(q)] = ws.parts[static_cast<size_t>(q)].z.data_ptr<float>();
        fuse_add(zs, p, rows, C, W.fuse, P.fuse_in, P.fuse_a, P.fuse_b, alpha, x);
      }
      float* a = P.a.data_ptr<float>();
      layer_norm(x, W.ln1.g, W.ln1.b, a, rows, C);
      float* k = P.k.data_ptr<float>();
      float* v = P.v.data_ptr<float>();
      float* q = P.q.data_ptr<float>();
      float* y = P.y.data_ptr<float>();
      float* t = P.t.data_ptr<float>();
      float* sc = P.scores.data_ptr<float>();
      dense_forward(W.key.w, W.key.b, a, k, rows, C, C);
      dense_forward(W.value.w, W.value.b, a, v, rows, C, C);
      const float* mask = masks[static_cast<size_t>(p)].data_ptr<float>();  // [B, 1, T2, T2]
      // The rows this layer outputs: every row, or in the last layer the one that is read.
      const int n_out = (last && one_row) ? static_cast<int>(B) : rows;
      if (last && one_row) {
        // Gather row last_row of each sequence: x and a -> [B, C].
        for (int b = 0; b < static_cast<int>(B); ++b) {
          std::memcpy(t + static_cast<size_t>(b) * C, a + (static_cast<size_t>(b) * T + last_row) * C, sizeof(float) * C);
          std::memcpy(y + static_cast<size_t>(b) * C, x + (static_cast<size_t>(b) * T + last_row) * C, sizeof(float) * C);
        }
        std::memcpy(x, y, sizeof(float) * n_out * C);  // x now holds the B rows
        dense_forward(W.query.w, W.query.b, t, q, n_out, C, C);
        for (int b = 0; b < static_cast<int>(B); ++b)
          attend(q + static_cast<size_t>(b) * C, C, k + static_cast<size_t>(b) * T * C, v + static_cast<size_t>(b) * T * C,
                 mask + (static_cast<size_t>(b) * T + last_row) * T, y + static_cast<size_t>(b) * C, C, 1, T, C, H,
                 scale, sc);
      } else {
        dense_forward(W.query.w, W.query.b, a, q, rows, C, C);
        for (int b = 0; b < static_cast<int>(B); ++b) {
          const size_t o = static_cast<size_t>(b) * T * C;
          attend(q + o, C, k + o, v + o, mask + static_cast<size_t>(b) * T * T, y + o, C, T, T, C, H, scale, sc);
        }
      }
      dense_forward(W.proj.w, W.proj.b, y, t, n_out, C, C);
      for (int e = 0; e < n_out * C; ++e) x[e] += t[e];
      layer_norm(x, W.ln2.g, W.ln2.b, a, n_out, C);
      const int F = W.fc1.out;
      auto hid = P.hidden.narrow(0, 0, n_out);
      dense_forward(W.fc1.w, W.fc1.b, a, hid.data_ptr<float>(), n_out, C, F);
      at::gelu_out(hid, hid);
      dense_forward(W.fc2.w, W.fc2.b, hid.data_ptr<float>(), t, n_out, F, C);
      float* hp = P.h.data_ptr<float>();
      for (int e = 0; e < n_out * C; ++e) hp[e] = x[e] + t[e];
      if (!last) {
        float* zn = P.z_next.data_ptr<float>();
        if (fused_next) {
          const auto& next = ws.weights.layers[static_cast<size_t>(p)][static_cast<size_t>(i + 1)].ln;
          layer_norm(hp, next.g, next.b, zn, rows, C);
        } else {
          std::memcpy(zn, hp, sizeof(float) * rows * C);
        }
      } else {
        // ln_f and the head.
        layer_norm(hp, ws.weights.ln_f[static_cast<size_t>(p)].g, ws.weights.ln_f[static_cast<size_t>(p)].b, a, n_out, C);
        const auto& hw = ws.weights.head[static_cast<size_t>(p)];
        auto lo = torch::empty({B, one_row ? 1 : T2, kNumClasses});
        dense_forward(hw.w, hw.b, a, lo.data_ptr<float>(), n_out, C, hw.out);
        out[static_cast<size_t>(p)] = lo;
      }
    });
    for (auto& P : ws.parts) std::swap(P.z, P.z_next);
  }
  return out;
}

}  // namespace bipo

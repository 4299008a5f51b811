#include "bipo/generate.h"

#include <fmt/format.h>

#include <malloc.h>

#include <cmath>
#include <limits>

#include "bipo/error.h"

namespace bipo {

void SampleOptions::validate(const TransformerConfig& config) const {
  if (!(temperature > 0.0) || !std::isfinite(temperature))
    throw Error(fmt::format("sampling: temperature must be > 0, got {}", temperature));
  if (top_k < 0 || top_k > kNumClasses)
    throw Error(fmt::format("sampling: top-k must be in [0, {}] (0 = off), got {}", kNumClasses, top_k));
  if (refine_passes < 0 || refine_passes > config.max_tokens())
    throw Error(fmt::format("sampling: refine passes must be in [0, {}] (0 = the official one pass per position), "
                            "got {}", config.max_tokens(), refine_passes));
  if (length < 0 || length > config.max_tokens())
    throw Error(fmt::format("sampling: length must be in [1, {}] tokens (0 = from END), got {}",
                            config.max_tokens(), length));
}

void keep_freed_memory() {
  mallopt(M_MMAP_THRESHOLD, 1 << 30);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
}

namespace {

// ban_end, then (sampling only) the temperature and top-k, over the last dim.
torch::Tensor shaped_logits(const torch::Tensor& logits, const SampleOptions& opts, bool ban_end) {
  auto l = logits;
  if (ban_end) {
    l = l.clone();
    l.select(-1, kEndId).fill_(-std::numeric_limits<float>::infinity());
  }
  if (opts.greedy) return l;
  if (opts.temperature != 1.0) l = l / opts.temperature;
  if (opts.top_k > 0 && opts.top_k < l.size(-1)) {
    auto kth = std::get<0>(l.topk(opts.top_k, -1)).select(-1, opts.top_k - 1).unsqueeze(-1);
    l = l.masked_fill(l < kth, -std::numeric_limits<float>::infinity());
  }
  return l;
}

}  // namespace

torch::Tensor sample_tokens(const torch::Tensor& logits, const SampleOptions& opts, torch::Generator& gen,
                            bool ban_end) {
  const auto l = shaped_logits(logits, opts, ban_end);
  if (opts.greedy) return l.argmax(1);
  return torch::multinomial(torch::softmax(l, 1), 1, /*replacement=*/false, gen).squeeze(1);
}

torch::Tensor sampling_probs(const torch::Tensor& logits, const SampleOptions& opts, bool ban_end) {
  return torch::softmax(shaped_logits(logits, opts, ban_end), -1);
}

torch::Tensor decode_lengths(const torch::Tensor& tokens) {
  if (tokens.dim() != 3 || tokens.size(1) != kNumParts)
    throw Error(fmt::format("decode_lengths: tokens must be [B, 6, T], got {}", shape_of(tokens)));
  // Positions before the first END = count of leading non-END ids.
  auto before = tokens.eq(kEndId).cumsum(2).eq(0).sum(2);  // [B, 6]
  return std::get<0>(before.min(1));
}

torch::Tensor cut_tokens(const torch::Tensor& tokens, int64_t length) {
  if (tokens.dim() != 2 || tokens.size(0) != kNumParts)
    throw Error(fmt::format("cut_tokens: tokens must be [6, T], got {}", shape_of(tokens)));
  if (length < 0 || length > tokens.size(1))
    throw Error(fmt::format("cut_tokens: length {} is outside [0, {}]", length, tokens.size(1)));
  if (length == 0) return torch::ones({kNumParts, 1}, torch::kLong);
  return tokens.narrow(1, 0, length).clone();
}

std::vector<torch::Generator> sampling_streams(const SampleOptions& opts, int64_t B, uint64_t salt) {
  std::vector<torch::Generator> gens;
  if (opts.row_seeds.empty()) {
    gens.push_back(at::detail::createCPUGenerator(opts.seed ^ salt));
    return gens;
  }
  if (static_cast<int64_t>(opts.row_seeds.size()) != B)
    throw Error(fmt::format("sampling: {} row seeds for a batch of {}", opts.row_seeds.size(), B));
  for (auto s : opts.row_seeds) gens.push_back(at::detail::createCPUGenerator(s ^ salt));
  return gens;
}

namespace {

// logits [B * 6, 513] -> [B * 6]: one stream for all rows, or batch row b's 6 parts from gens[b].
// Samples the 6 tokens of each row. With one stream per row, a row that `active` marks false
// (none of its parts is sampled at this position) draws nothing and gets the argmax, so that
// what a row's stream gives does not depend on the other rows of its batch (their masks).
torch::Tensor sample_rows(const torch::Tensor& logits, const SampleOptions& opts, std::vector<torch::Generator>& gens,
                          bool ban_end, const std::vector<char>* active = nullptr) {
  if (gens.size() == 1 || opts.greedy) return sample_tokens(logits, opts, gens[0], ban_end);
  std::vector<torch::Tensor> out;
  for (size_t b = 0; b < gens.size(); ++b) {
    const auto rows = logits.narrow(0, static_cast<int64_t>(b) * kNumParts, kNumParts);
    if (active && !(*active)[b])
      out.push_back(rows.argmax(-1));
    else
      out.push_back(sample_tokens(rows, opts, gens[b], ban_end));
  }
  return torch::cat(out);
}

void check_clip(BipoTransformer& model, const torch::Tensor& clip) {
  if (clip.dim() != 2 || clip.size(1) != model->config().clip_dim || clip.size(0) < 1)
    throw Error(fmt::format("generate: condition must be [B, {}], got {}", model->config().clip_dim,
                            shape_of(clip)));
  if (model->is_training()) throw Error("generate: the transformer must be in eval mode");
}

torch::Tensor stack_logits(const std::vector<torch::Tensor>& per_part) {
  return torch::stack(per_part, 1);  // 6 x [B, 513] -> [B, 6, 513]
}

}  // namespace

ArTrace run_ar_phase(BipoTransformer& model, const torch::Tensor& clip, const SampleOptions& opts,
                     const torch::Tensor& prefix) {
  check_clip(model, clip);
  opts.validate(model->config());
  torch::NoGradGuard ng;
  const int64_t B = clip.size(0);
  auto gens = sampling_streams(opts, B);
  const int64_t steps = opts.length > 0 ? opts.length : model->config().block_size;
  const int64_t P = prefix.defined() ? prefix.size(2) : 0;
  if (prefix.defined() && (prefix.dim() != 3 || prefix.size(0) != B || prefix.size(1) != kNumParts || P > steps))
    throw Error(fmt::format("generate: prefix must be [{}, 6, <= {}], got {}", B, steps, shape_of(prefix)));
  ArTrace tr;
  tr.tokens = torch::empty({B, kNumParts, steps}, torch::kLong);
  tr.logits = torch::empty({B, steps, kNumParts, kNumClasses});
  KvCache cache;
  torch::Tensor cond;
  if (opts.kv_cache) {
    cache = model->make_cache(B);
    cond = model->condition_embeddings(clip);
  }
  for (int64_t k = 0; k < steps; ++k) {
    torch::Tensor logits;  // [B, 6, 513]
    if (opts.kv_cache) {
      logits = stack_logits(model->step(cache, cond, k == 0 ? torch::Tensor() : tr.tokens.select(2, k - 1)));
    } else {
      auto out = model->forward_ar(tr.tokens.narrow(2, 0, k), clip);
      std::vector<torch::Tensor> last;
      for (auto& o : out) last.push_back(o.select(1, k));
      logits = stack_logits(last);
    }
    tr.logits.select(1, k).copy_(logits);
    const bool ban_end = opts.length > 0;
    auto next = sample_rows(logits.view({B * kNumParts, kNumClasses}), opts, gens, ban_end).view({B, kNumParts});
    if (k < P) next = prefix.select(2, k);
    tr.tokens.select(2, k).copy_(next);
  }
  return tr;
}

torch::Tensor fill_masked(BipoTransformer& model, const torch::Tensor& clip, const torch::Tensor& tokens,
                          const torch::Tensor& fill, const SampleOptions& opts, torch::Generator& gen,
                          bool ban_end) {
  std::vector<torch::Generator> gens = {gen};
  return fill_masked(model, clip, tokens, fill, opts, gens, ban_end);
}

namespace {

// The --refine-passes K decoding: K passes over the whole sequence; each samples every masked
// position and commits the most confident ceil(left / passes left) of each (row, part).
torch::Tensor fill_in_passes(BipoTransformer& model, const torch::Tensor& clip, torch::Tensor work,
                             const torch::Tensor& f, const SampleOptions& opts, std::vector<torch::Generator>& gens,
                             bool ban_end) {
  const int64_t B = work.size(0), T = work.size(2), K = opts.refine_passes;
  auto left = f.clone();  // [B, 6, T] still masked
  for (int64_t j = 0; j < K; ++j) {
    const auto n_left = left.sum(2);  // [B, 6]
    if (n_left.max().item<int64_t>() == 0) break;
    auto out = model->forward_bi(work, clip, {}, {});  // 6 x [B, T + 2, 513]; output n + 1 predicts token n
    const auto probs = sampling_probs(torch::stack(out, 1).narrow(2, 1, T), opts, ban_end);  // [B, 6, T, 513]
    torch::Tensor sampled;  // [B, 6, T]
    if (opts.greedy) {
      sampled = probs.argmax(-1);
    } else if (gens.size() == 1) {
      sampled = torch::multinomial(probs.reshape({B * kNumParts * T, kNumClasses}), 1, false, gens[0])
                    .view({B, kNumParts, T});
    } else {
      std::vector<torch::Tensor> rows;
      for (int64_t b = 0; b < B; ++b)
        rows.push_back(torch::multinomial(probs[b].reshape({kNumParts * T, kNumClasses}), 1, false,
                                          gens[static_cast<size_t>(b)]).view({kNumParts, T}));
      sampled = torch::stack(rows);
    }
    // Confidence = the probability of the drawn token; positions already known rank last.
    auto conf = probs.gather(-1, sampled.unsqueeze(-1)).squeeze(-1).masked_fill(left.logical_not(), -1.0f);
    const auto order = std::get<1>(conf.sort(/*stable=*/true, /*dim=*/2, /*descending=*/true));
    const auto rank = order.argsort(/*dim=*/static_cast<int64_t>(2), /*descending=*/false);
    const auto take = (n_left + (K - j - 1)).div(K - j, "floor");  // ceil(left / passes left)
    const auto commit = rank.lt(take.unsqueeze(2)).logical_and(left);
    work = torch::where(commit, sampled, work);
    left = left.logical_and(commit.logical_not());
  }
  return work;
}

}  // namespace

torch::Tensor fill_masked(BipoTransformer& model, const torch::Tensor& clip, const torch::Tensor& tokens,
                          const torch::Tensor& fill, const SampleOptions& opts, std::vector<torch::Generator>& gens,
                          bool ban_end) {
  check_clip(model, clip);
  if (gens.empty() || (gens.size() != 1 && static_cast<int64_t>(gens.size()) != clip.size(0)))
    throw Error(fmt::format("fill: {} generators for a batch of {}", gens.size(), clip.size(0)));
  const int64_t B = clip.size(0), T = tokens.size(2);
  if (tokens.dim() != 3 || tokens.size(0) != B || tokens.size(1) != kNumParts || fill.sizes() != tokens.sizes())
    throw Error(fmt::format("fill: tokens and fill mask must be [{}, 6, T], got {} and {}", B, shape_of(tokens),
                            shape_of(fill)));
  torch::NoGradGuard ng;
  auto work = tokens.clone();
  const auto f = fill.to(torch::kBool);
  work.masked_fill_(f, kMaskId);
  if (opts.refine_passes > 0) return fill_in_passes(model, clip, work, f, opts, gens, ban_end);
  const auto any = f.any(1).any(0);  // [T]
  auto any_acc = any.accessor<bool, 1>();
  const auto row_any = f.any(1);  // [B, T]: does row b sample anything at position n
  auto row_acc = row_any.accessor<bool, 2>();
  std::vector<char> active(static_cast<size_t>(B));
  ForwardOptions fo;
  for (int64_t n = 0; n < T; ++n) {
    if (!any_acc[n]) continue;
    fo.only_position = n + 1;  // output n + 1 predicts token n
    auto out = model->forward_bi(work, clip, {}, fo);
    std::vector<torch::Tensor> rows;
    for (auto& o : out) rows.push_back(o.squeeze(1));
    auto logits = stack_logits(rows).view({B * kNumParts, kNumClasses});
    for (int64_t b = 0; b < B; ++b) active[static_cast<size_t>(b)] = row_acc[b][n];
    auto next = sample_rows(logits, opts, gens, ban_end, &active).view({B, kNumParts});
    auto col = work.select(2, n);
    col.copy_(torch::where(f.select(2, n), next, col));
  }
  return work;
}

GenerateResult generate(BipoTransformer& model, const torch::Tensor& clip, const SampleOptions& opts) {
  check_clip(model, clip);
  opts.validate(model->config());
  torch::NoGradGuard ng;
  const int64_t B = clip.size(0), T = model->config().max_tokens();
  const auto tr = run_ar_phase(model, clip, opts);
  // The refinement continues the AR phase's random stream from a derived seed, so that
  // --no-refine and the full run share their phase-1 tokens.
  auto gens = sampling_streams(opts, B, kRefineSalt);
  GenerateResult r;
  torch::Tensor fill;
  bool ban_end = false;
  if (opts.length == 0) {
    r.tokens = tr.tokens.narrow(2, 0, T).clone();  // drop the 51st token
    fill = torch::zeros({B, kNumParts, T}, torch::kBool);
    fill.narrow(2, 0, T).slice(2, 0, T, 2).fill_(true);  // the code's [:, ::2]
  } else {
    const int64_t L = opts.length;
    r.tokens = torch::full({B, kNumParts, T}, kPadId, torch::kLong);
    r.tokens.narrow(2, 0, L).copy_(tr.tokens);
    if (L < T) r.tokens.select(2, L).fill_(kEndId);
    fill = torch::zeros({B, kNumParts, T}, torch::kBool);
    fill.narrow(2, 0, L).slice(2, 0, L, 2).fill_(true);
    ban_end = true;
  }
  r.phase1 = r.tokens.clone();
  if (opts.refine) r.tokens = fill_masked(model, clip, r.tokens, fill, opts, gens, ban_end);
  r.lengths = decode_lengths(r.tokens);
  return r;
}

}  // namespace bipo

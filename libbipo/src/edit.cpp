#include "bipo/edit.h"

#include <fmt/format.h>

#include <algorithm>
#include <sstream>

#include "bipo/error.h"

namespace bipo {

EditTask parse_edit_task(const std::string& name) {
  if (name == "inpaint") return EditTask::kInpaint;
  if (name == "outpaint") return EditTask::kOutpaint;
  if (name == "prefix") return EditTask::kPrefix;
  if (name == "suffix") return EditTask::kSuffix;
  throw Error(fmt::format("unknown edit task '{}' (expected inpaint, outpaint, prefix or suffix)", name));
}

const char* edit_task_name(EditTask t) {
  switch (t) {
    case EditTask::kInpaint: return "inpaint";
    case EditTask::kOutpaint: return "outpaint";
    case EditTask::kPrefix: return "prefix";
    case EditTask::kSuffix: return "suffix";
  }
  return "?";
}

std::vector<TokenWindow> task_windows(EditTask task, int64_t M) {
  if (M < 2) throw Error(fmt::format("{} edit needs at least 2 tokens (8 frames), got {}", edit_task_name(task), M));
  const int64_t q = M / 4, h = M / 2;
  switch (task) {
    case EditTask::kInpaint: return {{q, M - q}};
    case EditTask::kOutpaint:
      if (q == 0) return {{0, 1}, {M - 1, M}};  // M < 4: still regenerate something at each end
      return {{0, q}, {M - q, M}};
    case EditTask::kPrefix: return {{h, M}};
    case EditTask::kSuffix: return {{0, M - h}};
  }
  return {};
}

TokenWindow frames_to_tokens(int64_t a, int64_t b, int64_t n_frames) {
  if (a < 0 || b > n_frames || a >= b)
    throw Error(fmt::format("frame window {}:{} is empty or outside the motion's {} frames", a, b, n_frames));
  const int64_t M = n_frames / kFramesPerToken;
  TokenWindow w{a / kFramesPerToken, std::min(M, (b + kFramesPerToken - 1) / kFramesPerToken)};
  if (w.begin >= w.end)
    throw Error(fmt::format("frame window {}:{} covers no whole token of the motion's {} frames", a, b, n_frames));
  return w;
}

std::vector<std::pair<int64_t, int64_t>> parse_frame_windows(const std::string& text) {
  std::vector<std::pair<int64_t, int64_t>> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    const auto colon = item.find(':');
    size_t ia = 0, ib = 0;
    try {
      if (colon == std::string::npos) throw std::invalid_argument("no colon");
      const auto sa = item.substr(0, colon), sb = item.substr(colon + 1);
      const int64_t a = std::stoll(sa, &ia), b = std::stoll(sb, &ib);
      if (ia != sa.size() || ib != sb.size()) throw std::invalid_argument("trailing");
      out.emplace_back(a, b);
    } catch (const std::exception&) {
      throw Error(fmt::format("bad frame window '{}' in '{}' (expected A:B with integers, e.g. 40:120)", item, text));
    }
  }
  if (out.empty()) throw Error(fmt::format("no frame window in '{}' (expected A:B[,C:D])", text));
  return out;
}

void EditRequest::validate(const TransformerConfig& config) const {
  if (!tokens.defined() || tokens.dim() != 2 || tokens.size(0) != kNumParts)
    throw Error(fmt::format("edit: tokens must be [6, M], got {}", shape_of(tokens)));
  const int64_t M = tokens.size(1);
  if (M < 1 || M > config.max_tokens())
    throw Error(fmt::format("edit: the motion has {} tokens, the model takes 1 to {}", M, config.max_tokens()));
  const int64_t lo = tokens.min().item<int64_t>(), hi = tokens.max().item<int64_t>();
  if (lo < 0 || hi >= kNumCodes)
    throw Error(fmt::format("edit: token ids must be codes 0..{} (from the model's tokenizer), got [{}, {}]",
                            kNumCodes - 1, lo, hi));
  if (windows.empty()) throw Error("edit: no window to regenerate");
  for (const auto& w : windows)
    if (w.begin < 0 || w.end > M || w.begin >= w.end)
      throw Error(fmt::format("edit: token window {}:{} is empty or outside the motion's {} tokens", w.begin,
                              w.end, M));
  for (int p : parts)
    if (p < 0 || p >= kNumParts) throw Error(fmt::format("edit: part index {} is outside 0..5", p));
  if (allow_length_change) {
    if (windows.size() != 1 || windows[0].end != M || windows[0].begin < 1)
      throw Error("edit: a length change needs one window from a kept prefix to the end (a prefix edit)");
    if (!parts.empty() && parts.size() != kNumParts)
      throw Error("edit: a length change regenerates every part; it cannot be combined with --parts");
  }
}

torch::Tensor EditRequest::regenerate_mask() const {
  const int64_t M = tokens.size(1);
  auto m = torch::zeros({kNumParts, M}, torch::kBool);
  std::vector<int> ps = parts;
  if (ps.empty())
    for (int p = 0; p < kNumParts; ++p) ps.push_back(p);
  for (const auto& w : windows)
    for (int p : ps) m[p].narrow(0, w.begin, w.end - w.begin).fill_(true);
  return m;
}

namespace {

torch::Tensor edit_with_length_change(BipoTransformer& model, const torch::Tensor& clip,
                                      const EditRequest& r, const SampleOptions& opts) {
  const int64_t P = r.windows[0].begin, T = model->config().max_tokens();
  SampleOptions o = opts;
  o.length = 0;
  const auto tr = run_ar_phase(model, clip, o, r.tokens.narrow(1, 0, P).unsqueeze(0));
  auto tokens = tr.tokens.narrow(2, 0, T).clone();
  if (opts.refine) {
    auto fill = torch::zeros({1, kNumParts, T}, torch::kBool);
    for (int64_t n = P; n < T; ++n)
      if ((n - P) % 2 == 0) fill.select(2, n).fill_(true);  // even offsets of the generated span
    auto gens = sampling_streams(opts, 1, kRefineSalt);
    tokens = fill_masked(model, clip, tokens, fill, opts, gens, /*ban_end=*/false);
  }
  const int64_t L = decode_lengths(tokens)[0].item<int64_t>();
  auto out = tokens[0].narrow(1, 0, std::max<int64_t>(L, P)).clone();
  out.narrow(1, 0, P).copy_(r.tokens.narrow(1, 0, P));  // unchanged by construction; kept explicit
  return out;
}

}  // namespace

std::vector<torch::Tensor> edit_tokens(BipoTransformer& model, const torch::Tensor& clip,
                                       const std::vector<EditRequest>& requests, const SampleOptions& opts) {
  const auto& cfg = model->config();
  opts.validate(cfg);
  if (clip.dim() != 2 || clip.size(0) != static_cast<int64_t>(requests.size()) || clip.size(1) != cfg.clip_dim)
    throw Error(fmt::format("edit: condition must be [{}, {}], got {}", requests.size(), cfg.clip_dim, shape_of(clip)));
  for (size_t i = 0; i < requests.size(); ++i) {
    try {
      requests[i].validate(cfg);
    } catch (const Error& e) {
      throw Error(fmt::format("edit request {}: {}", i, e.what()));
    }
  }
  torch::NoGradGuard ng;
  std::vector<torch::Tensor> out(requests.size());
  // Fixed-length edits run as one batch; length-changing ones one by one (their prefixes differ).
  std::vector<int64_t> fixed;
  for (size_t i = 0; i < requests.size(); ++i) {
    if (requests[i].allow_length_change) {
      SampleOptions o = opts;
      o.seed = opts.seed + i;
      if (!opts.row_seeds.empty()) o.row_seeds = {opts.row_seeds.at(i)};
      out[i] = edit_with_length_change(model, clip.narrow(0, i, 1), requests[i], o);
    } else {
      fixed.push_back(static_cast<int64_t>(i));
    }
  }
  if (fixed.empty()) return out;
  const int64_t B = static_cast<int64_t>(fixed.size()), T = cfg.max_tokens();
  auto tokens = torch::full({B, kNumParts, T}, kPadId, torch::kLong);
  auto fill = torch::zeros({B, kNumParts, T}, torch::kBool);
  for (int64_t b = 0; b < B; ++b) {
    const auto& r = requests[fixed[b]];
    const int64_t M = r.tokens.size(1);
    tokens[b].narrow(1, 0, M).copy_(r.tokens);
    if (M < T) tokens[b].select(1, M).fill_(kEndId);
    fill[b].narrow(1, 0, M).copy_(r.regenerate_mask());
  }
  auto sub_clip = clip.index_select(0, torch::tensor(fixed, torch::kLong));
  SampleOptions fo = opts;
  if (!opts.row_seeds.empty()) {
    if (opts.row_seeds.size() != requests.size())
      throw Error(fmt::format("edit: {} row seeds for {} requests", opts.row_seeds.size(), requests.size()));
    fo.row_seeds.clear();
    for (auto i : fixed) fo.row_seeds.push_back(opts.row_seeds[i]);
  }
  auto gens = sampling_streams(fo, B);
  auto filled = fill_masked(model, sub_clip, tokens, fill, fo, gens, /*ban_end=*/true);
  for (int64_t b = 0; b < B; ++b) {
    const int64_t M = requests[fixed[b]].tokens.size(1);
    out[fixed[b]] = filled[b].narrow(1, 0, M).clone();
  }
  return out;
}

}  // namespace bipo

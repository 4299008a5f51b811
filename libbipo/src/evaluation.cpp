#include "bipo/evaluation.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numeric>

#include "bipo/error.h"
#include "bipo/tokenizer.h"
#include "motion/io/file.h"
#include "motion/io/npy.h"

namespace bipo {

namespace {

namespace fs = std::filesystem;

// Unbiased integer in [0, n) by rejection; std distributions differ between standard libraries
// and would make --seed results platform dependent.
uint64_t uniform_below(std::mt19937_64& rng, uint64_t n) {
  const uint64_t limit = std::numeric_limits<uint64_t>::max() - std::numeric_limits<uint64_t>::max() % n;
  uint64_t v;
  do v = rng(); while (v >= limit);
  return v % n;
}

std::string trim(const std::string& s) {
  const char* ws = " \t\r\n\v\f";
  const auto b = s.find_first_not_of(ws);
  if (b == std::string::npos) return "";
  return s.substr(b, s.find_last_not_of(ws) - b + 1);
}

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  size_t start = 0;
  while (true) {
    const size_t p = s.find(sep, start);
    out.push_back(s.substr(start, p == std::string::npos ? std::string::npos : p - start));
    if (p == std::string::npos) return out;
    start = p + 1;
  }
}

// float(x) as Python parses it, NaN -> 0 (the reference's f_tag/to_tag handling).
double parse_tag(const std::string& s, const std::string& what) {
  try {
    size_t used = 0;
    const double v = std::stod(trim(s), &used);
    if (used != trim(s).size()) throw std::invalid_argument("trailing characters");
    return std::isnan(v) ? 0.0 : v;
  } catch (const std::exception&) {
    const std::string t = trim(s);
    if (t == "nan" || t == "NaN") return 0.0;
    throw Error(fmt::format("{}: bad time tag '{}'", what, s));
  }
}

motion::FloatArray to_array(const torch::Tensor& t) {
  auto c = t.detach().to(torch::kCPU, torch::kFloat32).contiguous();
  motion::FloatArray a(motion::Shape(c.sizes().begin(), c.sizes().end()));
  std::memcpy(a.ptr(), c.data_ptr<float>(), sizeof(float) * a.data.size());
  return a;
}

motion::FloatArray cat_rows(const std::vector<torch::Tensor>& parts) {
  return to_array(torch::cat(parts, 0));
}

// Diversity with the reference's draw: choice(N, times) twice from NumPy's legacy generator,
// seeded from the run's generator.
double draw_diversity(const motion::FloatArray& emb, int64_t times, std::mt19937_64& rng) {
  const int64_t n = emb.dim(0);
  if (times <= 0) times = motion::diversity_times(n);
  if (n <= times)
    throw Error(fmt::format("Diversity needs more than {} samples (the protocol's pair count), "
                            "got {}; use a larger split",
                            times, n));
  motion::NumpyLegacyRandom np(static_cast<uint32_t>(rng()));
  const auto first = np.choice_without_replacement(n, times);
  const auto second = np.choice_without_replacement(n, times);
  return motion::diversity(emb, first, second);
}

motion::MeanCI summarize_values(const std::vector<RepeatMetrics>& runs,
                                double (*get)(const RepeatMetrics&)) {
  std::vector<double> v;
  for (const auto& r : runs)
    if (!std::isnan(get(r))) v.push_back(get(r));
  if (v.empty()) return {};
  return motion::mean_ci(v);
}

std::string cell(const motion::MeanCI& m) {
  if (m.n == 0) return "-";
  std::string ci = fmt::format("{:.3f}", m.ci95);
  if (ci.rfind("0.", 0) == 0) ci = ci.substr(1);
  return fmt::format("{:.3f}±{}", m.mean, ci);
}

nlohmann::json ci_json(const motion::MeanCI& m) {
  if (m.n == 0) return nullptr;
  return {{"mean", m.mean}, {"ci95", m.ci95}, {"n", m.n}};
}

void report(const EvalOptions& opt, const std::string& line) {
  if (opt.progress) opt.progress(line);
}

// Content hashes of what a repeat reads besides the options: the clips with their captions,
// the normalization, the evaluator's weights and buffers, and the thread count.
nlohmann::json checkpoint_inputs(Evaluator& evaluator, const std::vector<EvalClip>& clips,
                                 const motion::Normalizer& norm) {
  uint64_t hc = fnv1a64(nullptr, 0);
  for (const auto& c : clips) {
    hc = fnv1a64(c.name.data(), c.name.size() + 1, hc);
    hc = fnv1a64(c.features.data.data(), sizeof(float) * c.features.data.size(), hc);
    for (const auto& cap : c.captions) {
      hc = fnv1a64(cap.text.data(), cap.text.size() + 1, hc);
      for (const auto& t : cap.tokens) hc = fnv1a64(t.data(), t.size() + 1, hc);
      const double tags[2] = {cap.start, cap.end};
      hc = fnv1a64(tags, sizeof(tags), hc);
    }
  }
  uint64_t hn = fnv1a64(norm.mean.data.data(), sizeof(float) * norm.mean.data.size());
  hn = fnv1a64(norm.std.data.data(), sizeof(float) * norm.std.data.size(), hn);
  uint64_t he = fnv1a64(nullptr, 0);
  auto tensors = evaluator->parameters();
  for (const auto& b : evaluator->buffers()) tensors.push_back(b);
  for (const auto& t : tensors) {
    const auto c = t.detach().to(torch::kCPU, torch::kFloat32).contiguous();
    he = fnv1a64(c.data_ptr<float>(), sizeof(float) * static_cast<size_t>(c.numel()), he);
  }
  return {{"clips", fmt::format("{:016x}", hc)},
          {"n_clips", clips.size()},
          {"norm", fmt::format("{:016x}", hn)},
          {"evaluator", fmt::format("{:016x}", he)},
          {"threads", torch::get_num_threads()}};
}

// What a checkpoint must have been made with to be continued: the options that change the
// draws or the metrics (not `repeats`, which may grow), the inputs' hashes and the caller's
// checkpoint_key.
nlohmann::json checkpoint_options(const EvalOptions& o, const nlohmann::json& inputs) {
  nlohmann::json caller;
  try {
    caller = nlohmann::json::parse(o.checkpoint_key);
  } catch (const std::exception&) {
    caller = o.checkpoint_key;
  }
  const auto& s = o.set;
  return {{"seed", o.seed},
          {"mm", o.mm},
          {"mm_repeats", o.mm_repeats},
          {"mm_generations", o.mm_generations},
          {"mm_times", o.mm_times},
          {"diversity_times", o.diversity_times},
          {"split", s.split},
          {"batch_size", s.batch_size},
          {"min_frames", s.min_frames},
          {"max_frames", s.max_frames},
          {"max_motion_length", s.max_motion_length},
          {"max_text_len", s.max_text_len},
          {"unit_length", s.unit_length},
          {"fps", s.fps},
          {"inputs", inputs},
          {"caller", caller}};
}

void write_checkpoint(const EvalOptions& opt, const nlohmann::json& options, const std::string& method,
                      const std::vector<RepeatMetrics>& repeats, const std::mt19937_64& rng, uint64_t calls) {
  motion::AtomicFile out(opt.checkpoint, false);
  out.stream() << format_eval_checkpoint({method, options, rng, calls, repeats});
  out.commit();
}

// The checkpoint's text ("" when there is none), as rank 0 reads it: every rank continues from
// the same state even where the others cannot see the file. A file rank 0 cannot read stops
// every rank with rank 0's message at once (not after the group's timeout).
std::string read_checkpoint_text(const EvalOptions& opt, DistGroup* dist) {
  std::string text, error;
  if (!dist || dist->rank() == 0) {
    try {
      std::error_code ec;
      if (fs::exists(opt.checkpoint, ec)) {
        std::ifstream in(opt.checkpoint, std::ios::binary);
        if (!in) throw Error(fmt::format("'{}': cannot read the evaluation checkpoint", opt.checkpoint));
        text.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
        if (text.empty()) throw Error(fmt::format("'{}': the evaluation checkpoint is empty", opt.checkpoint));
      }
    } catch (const std::exception& e) {
      error = e.what();
    }
  }
  if (dist && dist->world_size() > 1) {
    // One byte says which: 'T' the text follows, 'E' rank 0's error.
    const auto got = dist->all_gather_strings((error.empty() ? "T" : "E") + (error.empty() ? text : error),
                                              "eval_checkpoint")[0];
    if (got.empty() || (got[0] != 'T' && got[0] != 'E'))
      throw Error("the evaluation checkpoint exchange: a malformed message from rank 0");
    if (got[0] == 'E') throw Error(got.substr(1));
    return got.substr(1);
  }
  if (!error.empty()) throw Error(error);
  return text;
}

std::string repeat_line(const std::string& method, int64_t r, int64_t n, const RepeatMetrics& m) {
  std::string s = fmt::format(
      "{}: repeat {}/{}: top1 {:.4f} top2 {:.4f} top3 {:.4f} FID {:.4f} MM-Dist {:.4f} "
      "Diversity {:.4f}",
      method, r + 1, n, m.r_precision[0], m.r_precision[1], m.r_precision[2], m.fid, m.mm_dist,
      m.diversity);
  if (!std::isnan(m.multimodality)) s += fmt::format(" MultiModality {:.4f}", m.multimodality);
  return s;
}

}  // namespace

void EvalSetOptions::validate() const {
  if (unit_length != 4) throw Error(fmt::format("eval set: unit_length must be 4, got {}", unit_length));
  if (min_frames < 2 * unit_length || min_frames >= max_frames)
    throw Error(fmt::format("eval set: need {} <= min_frames < max_frames, got {} and {}",
                            2 * unit_length, min_frames, max_frames));
  if (max_motion_length <= 0 || max_motion_length % unit_length ||
      (max_frames - 1) / unit_length * unit_length > max_motion_length)
    throw Error(fmt::format("eval set: max_motion_length {} must be a multiple of {} holding "
                            "every clip shorter than max_frames {}",
                            max_motion_length, unit_length, max_frames));
  if (max_text_len <= 0) throw Error(fmt::format("eval set: max_text_len must be > 0, got {}", max_text_len));
  if (batch_size <= 0) throw Error(fmt::format("eval set: batch_size must be > 0, got {}", batch_size));
  if (!(fps > 0)) throw Error(fmt::format("eval set: fps must be > 0, got {}", fps));
}

void EvalOptions::validate() const {
  set.validate();
  if (repeats <= 0) throw Error(fmt::format("eval: repeats must be > 0, got {}", repeats));
  if (mm && (mm_repeats <= 0 || mm_generations <= mm_times || mm_times <= 0))
    throw Error(fmt::format(
        "eval: MultiModality needs mm_repeats > 0 and mm_generations > mm_times > 0, got {}, {} "
        "and {}",
        mm_repeats, mm_generations, mm_times));
  if (diversity_times < 0)
    throw Error(fmt::format("eval: diversity_times must be >= 0, got {}", diversity_times));
}

std::vector<EvalClip> load_eval_clips(const std::string& root, const EvalSetOptions& opt,
                                      int64_t feature_dim) {
  opt.validate();
  const std::string split_path = (fs::path(root) / (opt.split + ".txt")).string();
  std::ifstream split_file(split_path);
  if (!split_file) throw Error(fmt::format("'{}': cannot open the split file", split_path));
  std::vector<EvalClip> items;
  std::vector<int64_t> lengths;
  std::string line;
  while (std::getline(split_file, line)) {
    const std::string id = trim(line);
    if (id.empty()) continue;
    const std::string feat_path = (fs::path(root) / "new_joint_vecs" / (id + ".npy")).string();
    const std::string text_path = (fs::path(root) / "texts" / (id + ".txt")).string();
    if (!fs::exists(feat_path) || !fs::exists(text_path)) continue;  // as the reference's except
    motion::FloatArray feats;
    try {
      feats = motion::read_npy_f32(feat_path);
    } catch (const std::exception& e) {
      throw Error(e.what());
    }
    if (feats.ndim() != 2 || feats.dim(1) != feature_dim)
      throw Error(fmt::format("'{}': expected features [N, {}], got {}", feat_path, feature_dim,
                              motion::shape_str(feats.shape)));
    if (std::any_of(feats.data.begin(), feats.data.end(), [](float v) { return std::isnan(v); }))
      continue;
    const int64_t n = feats.dim(0);
    if (n < opt.min_frames || n >= opt.max_frames) continue;
    std::ifstream tf(text_path);
    std::vector<motion::Caption> whole;
    std::string tline;
    int64_t k = 0;
    for (; std::getline(tf, tline); ++k) {
      if (trim(tline).empty()) continue;  // a blank line (the reference would drop the clip)
      const auto fields = split(trim(tline), '#');
      const std::string what = fmt::format("'{}' line {}", text_path, k + 1);
      if (fields.size() < 4)
        throw Error(fmt::format("{}: expected caption#tokens#start#end, got '{}'", what, tline));
      motion::Caption c;
      c.text = fields[0];
      c.tokens = split(fields[1], ' ');
      c.start = parse_tag(fields[2], what);
      c.end = parse_tag(fields[3], what);
      if (c.start == 0.0 && c.end == 0.0) {
        whole.push_back(std::move(c));
        continue;
      }
      // motion[int(f*fps) : int(to*fps)] with Python's clamping slice semantics.
      auto clamp = [n](int64_t v) { return std::clamp<int64_t>(v < 0 ? v + n : v, 0, n); };
      const int64_t b = clamp(static_cast<int64_t>(c.start * opt.fps));
      const int64_t e = clamp(static_cast<int64_t>(c.end * opt.fps));
      const int64_t m = std::max<int64_t>(0, e - b);
      if (m < opt.min_frames || m >= opt.max_frames) continue;
      EvalClip sub;
      sub.name = fmt::format("{}_{}", k, id);
      sub.features = motion::FloatArray({m, feature_dim});
      std::copy(feats.data.begin() + b * feature_dim, feats.data.begin() + e * feature_dim,
                sub.features.data.begin());
      sub.captions.push_back(std::move(c));
      lengths.push_back(m);
      items.push_back(std::move(sub));
    }
    if (!whole.empty()) {
      lengths.push_back(n);
      items.push_back({id, std::move(feats), std::move(whole)});
    }
  }
  if (items.empty())
    throw Error(fmt::format("'{}': no clip of split '{}' has captions and {} <= frames < {}", root,
                            opt.split, opt.min_frames, opt.max_frames));
  std::vector<size_t> order(items.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return lengths[a] < lengths[b]; });
  std::vector<EvalClip> sorted;
  sorted.reserve(items.size());
  for (size_t i : order) sorted.push_back(std::move(items[i]));
  return sorted;
}

std::vector<EvalBatch> sample_eval_epoch(const std::vector<EvalClip>& clips,
                                         const motion::Normalizer& norm,
                                         const motion::WordVectors& wv, const EvalSetOptions& opt,
                                         std::mt19937_64& rng) {
  opt.validate();
  const int64_t n = static_cast<int64_t>(clips.size()), bs = opt.batch_size;
  if (n < bs)
    throw Error(fmt::format("eval set: {} items is fewer than one batch of {}", n, bs));
  if (clips.empty() || norm.mean.numel() != clips[0].features.dim(1) ||
      norm.std.numel() != clips[0].features.dim(1))
    throw Error(fmt::format("eval set: mean/std have {}/{} values for {}-d features",
                            norm.mean.numel(), norm.std.numel(),
                            clips.empty() ? 0 : clips[0].features.dim(1)));
  const int64_t d = clips[0].features.dim(1), slots = opt.max_text_len + 2, wd = wv.dim();
  std::vector<int64_t> perm(n);
  std::iota(perm.begin(), perm.end(), 0);
  for (int64_t i = n - 1; i >= 1; --i) std::swap(perm[i], perm[uniform_below(rng, i + 1)]);

  std::vector<EvalBatch> batches;
  for (int64_t b0 = 0; b0 + bs <= n; b0 += bs) {
    struct Item {
      int64_t clip, m, start, sent_len;
      motion::TextFeatures text;
      std::string caption;
      std::vector<std::string> tokens;
    };
    std::vector<Item> batch;
    for (int64_t j = 0; j < bs; ++j) {
      const EvalClip& c = clips[perm[b0 + j]];
      Item it;
      it.clip = perm[b0 + j];
      const auto& cap = c.captions[uniform_below(rng, c.captions.size())];
      it.caption = cap.text;
      it.text = motion::text_features(wv, cap.tokens, opt.max_text_len);
      it.tokens = motion::wrap_tokens(cap.tokens, opt.max_text_len);
      it.sent_len = it.text.sent_len;
      const int64_t len = c.features.dim(0), u = opt.unit_length;
      const bool dbl = uniform_below(rng, 3) == 2;  // np.random.choice(['single', 'single', 'double'])
      it.m = dbl ? (len / u - 1) * u : (len / u) * u;
      it.start = static_cast<int64_t>(uniform_below(rng, len - it.m + 1));
      batch.push_back(std::move(it));
    }
    std::stable_sort(batch.begin(), batch.end(),
                     [](const Item& a, const Item& b) { return a.sent_len > b.sent_len; });
    EvalBatch out;
    out.word_embs = torch::zeros({bs, slots, wd});
    out.pos_ohot = torch::zeros({bs, slots, motion::kPosDim});
    out.sent_lens = torch::zeros({bs}, torch::kInt64);
    out.motions = torch::zeros({bs, opt.max_motion_length, d});
    out.m_lens = torch::zeros({bs}, torch::kInt64);
    float* we = out.word_embs.data_ptr<float>();
    float* po = out.pos_ohot.data_ptr<float>();
    float* mo = out.motions.data_ptr<float>();
    for (int64_t j = 0; j < bs; ++j) {
      const Item& it = batch[j];
      const EvalClip& c = clips[it.clip];
      std::copy(it.text.word_embs.data.begin(), it.text.word_embs.data.end(), we + j * slots * wd);
      std::copy(it.text.pos_ohot.data.begin(), it.text.pos_ohot.data.end(),
                po + j * slots * motion::kPosDim);
      out.sent_lens[j] = it.sent_len;
      out.m_lens[j] = it.m;
      float* dst = mo + j * opt.max_motion_length * d;
      for (int64_t t = 0; t < it.m; ++t)
        for (int64_t k = 0; k < d; ++k)
          dst[t * d + k] = (c.features.data[(it.start + t) * d + k] - norm.mean.data[k]) / norm.std.data[k];
      out.captions.push_back(it.caption);
      out.names.push_back(c.name);
      out.tokens.push_back(it.tokens);
    }
    batches.push_back(std::move(out));
  }
  return batches;
}

void EvalRow::summarize() {
  top1 = summarize_values(repeats, [](const RepeatMetrics& r) { return r.r_precision[0]; });
  top2 = summarize_values(repeats, [](const RepeatMetrics& r) { return r.r_precision[1]; });
  top3 = summarize_values(repeats, [](const RepeatMetrics& r) { return r.r_precision[2]; });
  fid = summarize_values(repeats, [](const RepeatMetrics& r) { return r.fid; });
  mm_dist = summarize_values(repeats, [](const RepeatMetrics& r) { return r.mm_dist; });
  diversity = summarize_values(repeats, [](const RepeatMetrics& r) { return r.diversity; });
  multimodality = summarize_values(repeats, [](const RepeatMetrics& r) { return r.multimodality; });
}

EvalRow evaluate_real(Evaluator& evaluator, const std::vector<EvalClip>& clips,
                      const motion::Normalizer& norm, const motion::WordVectors& wv,
                      const EvalOptions& opt) {
  opt.validate();
  evaluator->eval();
  std::mt19937_64 rng(opt.seed);
  EvalRow row;
  row.method = "Real motion";
  for (int64_t r = 0; r < opt.repeats; ++r) {
    const auto gt = sample_eval_epoch(clips, norm, wv, opt.set, rng);
    const auto other = sample_eval_epoch(clips, norm, wv, opt.set, rng);
    std::vector<torch::Tensor> gt_em, em, et;
    for (const auto& b : gt) gt_em.push_back(evaluator->motion_embedding(b.motions, b.m_lens));
    motion::MatchStats match;
    for (const auto& b : other) {
      auto [t, m] = evaluator->co_embeddings(b.word_embs, b.pos_ohot, b.sent_lens, b.motions, b.m_lens);
      match += motion::match_batch(to_array(t), to_array(m));
      em.push_back(m);
    }
    RepeatMetrics rm;
    const auto em_all = cat_rows(em);
    rm.r_precision = match.r_precision();
    rm.mm_dist = match.mm_dist();
    rm.fid = motion::fid(cat_rows(gt_em), em_all);
    rm.diversity = draw_diversity(em_all, opt.diversity_times, rng);
    row.repeats.push_back(rm);
    report(opt, repeat_line(row.method, r, opt.repeats, rm));
  }
  row.summarize();
  return row;
}

EvalRow evaluate_source(Evaluator& evaluator, MotionSource& source,
                        const std::vector<EvalClip>& clips, const motion::Normalizer& norm,
                        const motion::WordVectors& wv, const EvalOptions& opt, DistGroup* dist) {
  opt.validate();
  evaluator->eval();
  std::mt19937_64 rng(opt.seed);
  EvalRow row;
  row.method = source.name();
  const int64_t t_max = opt.set.max_motion_length;
  const int world = dist ? dist->world_size() : 1, me = dist ? dist->rank() : 0;
  uint64_t calls = 0;  // the source's calls in the repeats before this one, in one process
  const auto t0 = std::chrono::steady_clock::now();
  int64_t first = 0;
  nlohmann::json ck_options;
  if (!opt.checkpoint.empty()) {
    ck_options = checkpoint_options(opt, checkpoint_inputs(evaluator, clips, norm));
    const std::string text = read_checkpoint_text(opt, dist);
    if (!text.empty()) {
      const auto c = parse_eval_checkpoint(text, opt.checkpoint);
      check_eval_checkpoint(c, ck_options, row.method, opt.repeats, opt.checkpoint);
      rng = c.rng;
      calls = c.calls;
      row.repeats = c.repeats;
      first = static_cast<int64_t>(c.repeats.size());
      report(opt, fmt::format("{}: continuing from '{}' after repeat {}/{}", row.method, opt.checkpoint,
                              first, opt.repeats));
    }
  }
  for (int64_t r = first; r < opt.repeats; ++r) {
    const bool with_mm = opt.mm && r < opt.mm_repeats;
    const int64_t n_gen = with_mm ? opt.mm_generations : 1;
    const auto batches = sample_eval_epoch(clips, norm, wv, opt.set, rng);
    const int64_t nb = static_cast<int64_t>(batches.size());
    // Per batch [bs, 3 + mm generations, E]: the text, GT and generated embeddings, then the
    // MultiModality generations; this rank fills the batches it owns.
    std::vector<torch::Tensor> emb(static_cast<size_t>(nb));
    for (int64_t bi = me; bi < nb; bi += world) {
      const auto& b = batches[static_cast<size_t>(bi)];
      const int64_t bs = b.motions.size(0), d = b.motions.size(2);
      source.seek(calls + static_cast<uint64_t>(bi * n_gen));
      std::vector<torch::Tensor> parts;
      for (int64_t i = 0; i < n_gen; ++i) {
        auto [motions, lens] = source.generate(b, i);
        if (motions.dim() != 3 || motions.size(0) != bs || motions.size(2) != d ||
            lens.dim() != 1 || lens.size(0) != bs)
          throw Error(fmt::format("{}: generated motions must be [{}, T, {}] with lengths [{}]",
                                  source.name(), bs, d, bs));
        const int64_t t = std::min<int64_t>(motions.size(1), t_max);
        auto padded = torch::zeros({bs, t_max, d});
        padded.narrow(1, 0, t).copy_(motions.narrow(1, 0, t));
        auto pred_len = lens.to(torch::kInt64).clamp_max(t_max);
        const auto em_pred = evaluator->motion_embedding(padded, pred_len);
        if (i == 0) {
          parts.push_back(evaluator->text_embedding(b.word_embs, b.pos_ohot, b.sent_lens).unsqueeze(1));
          parts.push_back(evaluator->motion_embedding(b.motions, b.m_lens).unsqueeze(1));
          parts.push_back(em_pred.unsqueeze(1));
        }
        if (with_mm) parts.push_back(em_pred.unsqueeze(1));
      }
      emb[static_cast<size_t>(bi)] = torch::cat(parts, 1);
      report(opt, fmt::format("{}: repeat {}/{}: batch {}/{}", row.method, r + 1, opt.repeats,
                              bi + 1, batches.size()));
    }
    calls += static_cast<uint64_t>(nb * n_gen);
    if (dist && nb > 0) {
      // Equal shapes for Gloo: every rank sends ceil(nb / N) batch slots, its batches in order.
      const int64_t slots = (nb + world - 1) / world;
      const int64_t bs = batches[0].motions.size(0), k = 3 + (with_mm ? n_gen : 0);
      const int64_t e = evaluator->config().dim_coemb_hidden;
      auto mine = torch::zeros({slots, bs, k, e});
      for (int64_t bi = me, j = 0; bi < nb; bi += world, ++j) mine[j].copy_(emb[static_cast<size_t>(bi)]);
      const auto all = dist->all_gather_cat(mine);  // [N * slots, bs, k, e]
      for (int64_t bi = 0; bi < nb; ++bi) emb[static_cast<size_t>(bi)] = all[(bi % world) * slots + bi / world];
    }
    std::vector<torch::Tensor> gt_em, pred_em, mm_em;
    motion::MatchStats match;
    for (const auto& e : emb) {
      const auto et = e.select(1, 0), em_pred = e.select(1, 2);
      gt_em.push_back(e.select(1, 1));
      pred_em.push_back(em_pred);
      match += motion::match_batch(to_array(et.contiguous()), to_array(em_pred.contiguous()));
      if (with_mm) mm_em.push_back(e.narrow(1, 3, n_gen));
    }
    RepeatMetrics rm;
    const auto pred_all = cat_rows(pred_em);
    rm.r_precision = match.r_precision();
    rm.mm_dist = match.mm_dist();
    rm.fid = motion::fid(cat_rows(gt_em), pred_all);
    rm.diversity = draw_diversity(pred_all, opt.diversity_times, rng);
    if (with_mm) {
      motion::NumpyLegacyRandom np(static_cast<uint32_t>(rng()));
      const auto first = np.choice_without_replacement(n_gen, opt.mm_times);
      const auto second = np.choice_without_replacement(n_gen, opt.mm_times);
      rm.multimodality = motion::multimodality(to_array(torch::cat(mm_em, 0).contiguous()), first, second);
    }
    row.repeats.push_back(rm);
    report(opt, repeat_line(row.method, r, opt.repeats, rm));
    if (!opt.checkpoint.empty() && me == 0)
      write_checkpoint(opt, ck_options, row.method, row.repeats, rng, calls);
  }
  const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (opt.repeats > first)
    report(opt, fmt::format("{}: {:.1f} s for {} repeat{} ({:.2f} s each)", row.method, sec, opt.repeats - first,
                            opt.repeats - first == 1 ? "" : "s", sec / static_cast<double>(opt.repeats - first)));
  row.summarize();
  return row;
}

std::string format_table_markdown(const std::vector<EvalRow>& rows) {
  std::string s =
      "| Methods | R-Precision Top-1 ↑ | Top-2 ↑ | Top-3 ↑ | FID ↓ | MM-Dist ↓ | Diversity → | "
      "MultiModality ↑ |\n|---|---|---|---|---|---|---|---|\n";
  for (const auto& r : rows)
    s += fmt::format("| {} | {} | {} | {} | {} | {} | {} | {} |\n", r.method, cell(r.top1),
                     cell(r.top2), cell(r.top3), cell(r.fid), cell(r.mm_dist), cell(r.diversity),
                     cell(r.multimodality));
  return s;
}

std::string format_table_json(const std::vector<EvalRow>& rows, const std::string& extra_json) {
  nlohmann::json j = nlohmann::json::parse(extra_json);
  j["rows"] = nlohmann::json::array();
  for (const auto& r : rows) {
    nlohmann::json per = nlohmann::json::array();
    for (const auto& m : r.repeats) per.push_back(repeat_to_json(m));
    j["rows"].push_back({{"method", r.method},
                         {"repeats", r.repeats.size()},
                         {"metrics",
                          {{"top1", ci_json(r.top1)},
                           {"top2", ci_json(r.top2)},
                           {"top3", ci_json(r.top3)},
                           {"fid", ci_json(r.fid)},
                           {"mm_dist", ci_json(r.mm_dist)},
                           {"diversity", ci_json(r.diversity)},
                           {"multimodality", ci_json(r.multimodality)}}},
                         {"per_repeat", per}});
  }
  return j.dump(2) + "\n";
}

}  // namespace bipo

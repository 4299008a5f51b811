#include "bipo_train/text_train.h"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <random>
#include <unordered_map>

#include "bipo/error.h"
#include "bipo/tokenizer.h"
#include "motion/io/npy.h"

namespace bipo {
namespace {

torch::Tensor to_tensor(const motion::FloatArray& a) {
  return torch::from_blob(const_cast<float*>(a.data.data()), a.shape, torch::kFloat).clone();
}

std::vector<std::string> read_lines(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw Error("cannot open '" + path + "'");
  std::vector<std::string> out;
  std::string line;
  while (std::getline(f, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    out.push_back(line);
  }
  return out;
}

double parse_time(const std::string& s, const std::string& what) {
  if (s.empty()) return 0.0;
  try {
    const double v = std::stod(s);
    return std::isnan(v) ? 0.0 : v;
  } catch (const std::exception&) {
    throw Error(what + ": bad time '" + s + "'");
  }
}

// [B] motions [T_i, D] -> padded [B, T, D] and lengths [B]; crops to max_frames, from starts[b]
// when given (else the first frames).
std::pair<torch::Tensor, torch::Tensor> motion_batch(const std::vector<const torch::Tensor*>& motions,
                                                     int64_t max_frames, const std::vector<int64_t>* starts) {
  int64_t t = 1;
  for (const auto* m : motions) t = std::max(t, std::min(max_frames, m->size(0)));
  const int64_t d = motions.front()->size(1);
  auto x = torch::zeros({static_cast<int64_t>(motions.size()), t, d});
  auto lengths = torch::empty({static_cast<int64_t>(motions.size())}, torch::kLong);
  for (size_t b = 0; b < motions.size(); ++b) {
    const auto& m = *motions[b];
    const int64_t n = std::min(max_frames, m.size(0));
    const int64_t start = starts ? (*starts)[b] : 0;
    x[static_cast<int64_t>(b)].slice(0, 0, n).copy_(m.slice(0, start, start + n));
    lengths[static_cast<int64_t>(b)] = n;
  }
  return {x, lengths};
}

// A generator for one (seed, epoch, row) triple (row -1: the epoch's shuffle); splitmix64 mixing,
// so neighbouring triples give unrelated streams.
std::mt19937_64 draws(uint64_t seed, int epoch, int64_t row) {
  auto mix = [](uint64_t z) {
    z += 0x9E3779B97F4A7C15ULL;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
  };
  return std::mt19937_64(mix(mix(mix(seed) ^ static_cast<uint64_t>(epoch)) ^ static_cast<uint64_t>(row + 1)));
}

}  // namespace

std::vector<TextMotionPair> load_text_motion_pairs(const std::string& root,
                                                   const std::string& split, double fps,
                                                   int64_t min_frames) {
  namespace fs = std::filesystem;
  const fs::path r(root);
  const auto mean = to_tensor(motion::read_npy_f32((r / "Mean.npy").string()));
  const auto std_ = to_tensor(motion::read_npy_f32((r / "Std.npy").string()));
  std::vector<std::string> ids;
  const auto split_file = r / (split + ".txt");
  if (fs::exists(split_file)) {
    for (auto& l : read_lines(split_file.string()))
      if (!l.empty()) ids.push_back(l);
  } else if (split == "all") {
    for (const auto& e : fs::directory_iterator(r / "new_joint_vecs"))
      if (e.path().extension() == ".npy") ids.push_back(e.path().stem().string());
    std::sort(ids.begin(), ids.end());
  } else {
    throw Error("dataset '" + root + "' has no split file '" + split_file.string() + "'");
  }
  std::vector<TextMotionPair> out;
  for (const auto& id : ids) {
    const auto text_path = r / "texts" / (id + ".txt");
    const auto feat_path = r / "new_joint_vecs" / (id + ".npy");
    if (!fs::exists(text_path) || !fs::exists(feat_path)) continue;
    auto feats = to_tensor(motion::read_npy_f32(feat_path.string()));  // [N, D]
    if (feats.dim() != 2 || feats.size(1) != mean.size(0))
      throw Error("'" + feat_path.string() + "': expected [N, " + std::to_string(mean.size(0)) +
                  "] features");
    feats = (feats - mean) / std_;
    const auto lines = read_lines(text_path.string());
    for (size_t li = 0; li < lines.size(); ++li) {
      if (lines[li].empty()) continue;
      const std::string what = text_path.string() + " line " + std::to_string(li + 1);
      std::vector<std::string> f;
      size_t pos = 0;
      while (true) {
        const size_t h = lines[li].find('#', pos);
        f.push_back(lines[li].substr(pos, h == std::string::npos ? std::string::npos : h - pos));
        if (h == std::string::npos) break;
        pos = h + 1;
      }
      if (f[0].empty()) throw Error(what + ": empty caption");
      const double start = f.size() > 2 ? parse_time(f[2], what) : 0.0;
      const double end = f.size() > 3 ? parse_time(f[3], what) : 0.0;
      torch::Tensor m = feats;
      if (start != 0.0 || end != 0.0) {
        const int64_t a = static_cast<int64_t>(start * fps),
                      b = std::min<int64_t>(static_cast<int64_t>(end * fps), feats.size(0));
        if (b - a < min_frames) continue;
        m = feats.slice(0, a, b);
      }
      if (m.size(0) < min_frames) continue;
      out.push_back({id, f[0], m.contiguous()});
    }
  }
  return out;
}

void TextTrainOptions::validate() const {
  const auto pos = [](double v, const char* name) {
    if (!(v > 0))
      throw Error(std::string("text training: ") + name + " must be positive, got " +
                  std::to_string(v));
  };
  pos(epochs, "epochs");
  if (batch_size < 2)
    throw Error("text training: batch_size must be at least 2, got " + std::to_string(batch_size));
  pos(lr, "lr");
  pos(temperature, "temperature");
  pos(min_count, "min_count");
  if (word_dropout < 0 || word_dropout >= 1)
    throw Error("text training: word_dropout must be in [0, 1), got " +
                std::to_string(word_dropout));
  pos(static_cast<double>(max_frames), "max_frames");
  pos(static_cast<double>(embed_dim), "embed_dim");
  pos(static_cast<double>(hidden), "hidden");
  pos(static_cast<double>(motion_hidden), "motion_hidden");
  pos(static_cast<double>(out_dim), "out_dim");
}

MotionEncoderImpl::MotionEncoderImpl(int64_t feature_dim, int64_t hidden, int64_t out_dim) {
  input = register_module("input", torch::nn::Linear(feature_dim, hidden));
  gru = register_module(
      "gru",
      torch::nn::GRU(torch::nn::GRUOptions(hidden, hidden).batch_first(true).bidirectional(true)));
  proj = register_module("proj", torch::nn::Linear(2 * hidden, out_dim));
}

torch::Tensor MotionEncoderImpl::forward(const torch::Tensor& x, const torch::Tensor& lengths) {
  // Frames are averaged in groups of kPool before the GRU: captions describe the motion at a
  // coarser rate than 20 fps, and it makes the recurrence kPool times shorter.
  const auto h0 = torch::leaky_relu(input->forward(x), 0.2);  // [B, T, H]
  const auto pooled =
      torch::avg_pool1d(h0.transpose(1, 2), {kPool}, {kPool}, {0}, true, false).transpose(1, 2);
  const auto plen =
      (lengths.to(torch::kLong) + (kPool - 1)).div(kPool, "floor").clamp_max(pooled.size(1));
  const auto packed = torch::nn::utils::rnn::pack_padded_sequence(pooled, plen, true, false);
  const auto h = std::get<1>(gru->forward_with_packed_input(packed));  // [2, B, H]
  return torch::nn::functional::normalize(proj->forward(torch::cat({h[0], h[1]}, -1)),
                                          torch::nn::functional::NormalizeFuncOptions().dim(-1));
}

TextTrainResult train_builtin_text(const std::vector<TextMotionPair>& pairs,
                                   const TextTrainOptions& o,
                                   const std::function<void(int, double)>& on_epoch, DistGroup* dist) {
  o.validate();
  if (pairs.size() < 2)
    throw Error("text training needs at least 2 (motion, caption) pairs, got " +
                std::to_string(pairs.size()));
  const int64_t d = pairs.front().motion.size(1);
  for (const auto& p : pairs)
    if (p.motion.dim() != 2 || p.motion.size(1) != d || p.motion.size(0) < 1)
      throw Error("text training: motion of '" + p.id + "' must be [T, " + std::to_string(d) + "]");
  torch::manual_seed(o.seed);
  std::vector<std::string> captions;
  for (const auto& p : pairs) captions.push_back(p.caption);
  TextTrainResult r;
  r.vocab = WordVocab::build(captions, o.min_count);
  BuiltinTextConfig tc;
  tc.vocab_size = r.vocab.size();
  tc.embed_dim = o.embed_dim;
  tc.hidden = o.hidden;
  tc.out_dim = o.out_dim;
  r.text = BuiltinTextModel(tc);
  r.motion = MotionEncoder(d, o.motion_hidden, o.out_dim);
  std::vector<torch::Tensor> params = r.text->parameters();
  for (auto& p : r.motion->parameters()) params.push_back(p);
  if (dist) {
    // The ranks agree on the recipe and the data before the first step.
    uint64_t h = fnv1a64("", 0);
    for (const auto& p : pairs) {
      h = fnv1a64(p.caption.data(), p.caption.size(), h);
      h = fnv1a64(p.motion.data_ptr(), p.motion.nbytes(), h);
    }
    const nlohmann::json fp = {{"epochs", o.epochs}, {"batch_size", o.batch_size}, {"lr", o.lr},
                               {"temperature", o.temperature}, {"min_count", o.min_count},
                               {"word_dropout", o.word_dropout}, {"max_frames", o.max_frames},
                               {"embed_dim", o.embed_dim}, {"hidden", o.hidden},
                               {"motion_hidden", o.motion_hidden}, {"out_dim", o.out_dim},
                               {"seed", o.seed}, {"pairs", pairs.size()},
                               {"data", fmt::format("{:016x}", h)}};
    check_same_config(*dist, fp.dump(), "text training config");
    torch::NoGradGuard ng;
    dist->broadcast(params);  // every replica starts from rank 0's weights
  }
  torch::optim::Adam opt(params, torch::optim::AdamOptions(o.lr));
  std::vector<std::vector<std::string>> words;
  for (const auto& c : captions) words.push_back(builtin_words(c));
  // Caption identity, so that equal captions in a batch are not each other's negatives.
  std::unordered_map<std::string, int64_t> caption_id;
  std::vector<int64_t> cid;
  for (const auto& c : captions)
    cid.push_back(caption_id.emplace(c, static_cast<int64_t>(caption_id.size())).first->second);
  const size_t bs = std::min<size_t>(static_cast<size_t>(o.batch_size), pairs.size());
  std::vector<size_t> order(pairs.size());
  std::uniform_real_distribution<double> unif(0.0, 1.0);
  const int rank = dist ? dist->rank() : 0, world = dist ? dist->world_size() : 1;
  r.text->train();
  r.motion->train();
  for (int epoch = 0; epoch < o.epochs; ++epoch) {
    std::iota(order.begin(), order.end(), 0);
    auto shuffle_rng = draws(o.seed, epoch, -1);
    std::shuffle(order.begin(), order.end(), shuffle_rng);
    double total = 0;
    int n_batches = 0;
    for (size_t b0 = 0; b0 + 2 <= order.size(); b0 += bs) {
      const size_t b1 = std::min(order.size(), b0 + bs);
      // The whole global batch is built on every rank (the same padding everywhere); each rank
      // encodes its slice of the rows.
      std::vector<std::vector<std::string>> bw;
      std::vector<const torch::Tensor*> bm;
      std::vector<int64_t> bc, starts;
      std::vector<std::mt19937_64> row_rng;
      for (size_t i = b0; i < b1; ++i) {
        bw.push_back(words[order[i]]);
        bm.push_back(&pairs[order[i]].motion);
        bc.push_back(cid[order[i]]);
        row_rng.push_back(draws(o.seed, epoch, static_cast<int64_t>(i)));
        const int64_t len = pairs[order[i]].motion.size(0), n = std::min(o.max_frames, len);
        starts.push_back(len > n ? static_cast<int64_t>(row_rng.back()() % static_cast<uint64_t>(len - n + 1)) : 0);
      }
      auto [ids, lens] = builtin_batch(r.vocab, bw, tc.max_words, nullptr);
      if (o.word_dropout > 0) {
        auto* pi = ids.data_ptr<int64_t>();
        for (int64_t row = 0; row < ids.size(0); ++row)
          for (int64_t k = 0; k < ids.size(1); ++k) {
            int64_t& id = pi[row * ids.size(1) + k];
            if (id != WordVocab::kPad && unif(row_rng[static_cast<size_t>(row)]) < o.word_dropout) id = WordVocab::kUnk;
          }
      }
      auto [x, mlens] = motion_batch(bm, o.max_frames, &starts);
      const auto n = static_cast<int64_t>(bc.size());
      const auto [r0, r1] = rank_slice(n, rank, world);
      torch::Tensor t, m;  // [B, E]
      if (r1 > r0) {
        t = r.text->forward(ids.narrow(0, r0, r1 - r0), lens.narrow(0, r0, r1 - r0));
        m = r.motion->forward(x.narrow(0, r0, r1 - r0), mlens.narrow(0, r0, r1 - r0));
      } else {
        t = m = torch::zeros({0, o.out_dim});
      }
      if (dist) {
        t = all_gather_rows(*dist, t, n);
        m = all_gather_rows(*dist, m, n);
      }
      auto logits = m.matmul(t.t()) / o.temperature;  // [B, B]
      const auto c = torch::tensor(bc, torch::kLong);
      const auto same =
          c.unsqueeze(0).eq(c.unsqueeze(1)).logical_and(torch::eye(n, torch::kBool).logical_not());
      logits = logits.masked_fill(same, -1e9);
      const auto target = torch::arange(n, torch::kLong);
      const auto loss = 0.5 * (torch::nn::functional::cross_entropy(logits, target) +
                               torch::nn::functional::cross_entropy(logits.t(), target));
      opt.zero_grad();
      if (loss.requires_grad()) loss.backward();
      if (dist) {
        // Every rank holds the same loss over the gathered rows; its gradient is the sum of
        // the ranks' parts.
        std::vector<double> none;
        all_reduce_gradients(*dist, params, 1.0, none,
                             fmt::format("the gradient all-reduce of epoch {} batch {}", epoch + 1, n_batches + 1));
      }
      torch::nn::utils::clip_grad_norm_(params, 1.0);
      opt.step();
      total += loss.item<double>();
      ++n_batches;
    }
    const double mean = n_batches ? total / n_batches : 0.0;
    r.epoch_loss.push_back(mean);
    if (on_epoch) on_epoch(epoch, mean);
  }
  r.text->eval();
  r.motion->eval();
  return r;
}

void save_text_train_result(const std::string& path, TextTrainResult& result,
                            const std::map<std::string, std::string>& metadata) {
  StateDict extra;
  for (const auto& [k, v] : module_state(*result.motion))
    extra["motion_encoder." + k] = v.to(torch::kFloat);
  auto meta = metadata;
  meta["motion_feature_dim"] = std::to_string(result.motion->input->weight.size(1));
  meta["motion_hidden"] = std::to_string(result.motion->input->weight.size(0));
  save_builtin_text(path, result.text, result.vocab, extra, meta);
}

MotionEncoder load_motion_encoder(const BuiltinTextWeights& w) {
  const StateDict sd = strip_prefix(w.extra, "motion_encoder.");
  const auto in = sd.find("input.weight");
  if (in == sd.end())
    throw Error("builtin text weights hold no motion encoder ('motion_encoder.input.weight')");
  MotionEncoder m(in->second.size(1), in->second.size(0), w.model->config().out_dim);
  load_into(*m, sd, "motion encoder");
  m->eval();
  return m;
}

RetrievalScores text_retrieval(BuiltinTextModel& text, const WordVocab& vocab,
                               MotionEncoder& motion, const std::vector<TextMotionPair>& pairs) {
  RetrievalScores s;
  if (pairs.empty()) return s;
  torch::NoGradGuard ng;
  std::vector<std::string> distinct;
  std::unordered_map<std::string, int64_t> index;
  for (const auto& p : pairs)
    if (index.emplace(p.caption, static_cast<int64_t>(distinct.size())).second)
      distinct.push_back(p.caption);
  std::vector<torch::Tensor> temb, memb;
  for (size_t b = 0; b < distinct.size(); b += 256) {
    std::vector<std::vector<std::string>> w;
    for (size_t i = b; i < std::min(distinct.size(), b + 256); ++i)
      w.push_back(builtin_words(distinct[i]));
    auto [ids, lens] = builtin_batch(vocab, w, text->config().max_words, nullptr);
    temb.push_back(text->forward(ids, lens));
  }
  for (size_t b = 0; b < pairs.size(); b += 64) {
    std::vector<const torch::Tensor*> ms;
    for (size_t i = b; i < std::min(pairs.size(), b + 64); ++i) ms.push_back(&pairs[i].motion);
    auto [x, lens] = motion_batch(ms, 196, nullptr);
    memb.push_back(motion->forward(x, lens));
  }
  const auto sim = torch::cat(memb).matmul(torch::cat(temb).t());  // [N, C]
  const auto k = std::min<int64_t>(3, static_cast<int64_t>(distinct.size()));
  const auto top = std::get<1>(sim.topk(k, 1));  // [N, k]
  for (size_t i = 0; i < pairs.size(); ++i) {
    const int64_t want = index.at(pairs[i].caption);
    const auto row = top[static_cast<int64_t>(i)];
    if (row[0].item<int64_t>() == want) s.top1 += 1;
    for (int64_t j = 0; j < k; ++j)
      if (row[j].item<int64_t>() == want) s.top3 += 1;
  }
  s.n = static_cast<int64_t>(pairs.size());
  s.top1 /= static_cast<double>(s.n);
  s.top3 /= static_cast<double>(s.n);
  s.chance_top1 = 1.0 / static_cast<double>(distinct.size());
  return s;
}

}  // namespace bipo

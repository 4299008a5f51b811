#include "bipo_train/evaluator_training.h"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <map>
#include <set>

#include "bipo/error.h"
#include "bipo/tokenizer.h"
#include "motion/text/word_vectorizer.h"

namespace bipo_train {

namespace nn = torch::nn;
using bipo::Error;

MovementConvDecoderImpl::MovementConvDecoderImpl(int64_t input_size, int64_t hidden_size,
                                                 int64_t output_size) {
  main = register_module(
      "main",
      nn::Sequential(
          nn::ConvTranspose1d(nn::ConvTranspose1dOptions(input_size, hidden_size, 4).stride(2).padding(1)),
          nn::LeakyReLU(nn::LeakyReLUOptions().negative_slope(0.2)),
          nn::ConvTranspose1d(nn::ConvTranspose1dOptions(hidden_size, output_size, 4).stride(2).padding(1)),
          nn::LeakyReLU(nn::LeakyReLUOptions().negative_slope(0.2))));
  out_net = register_module("out_net", nn::Linear(output_size, output_size));
}

torch::Tensor MovementConvDecoderImpl::forward(const torch::Tensor& inputs) {
  return out_net->forward(main->forward(inputs.permute({0, 2, 1})).permute({0, 2, 1}));
}

void init_t2m_weights(nn::Module& m) {
  torch::NoGradGuard no_grad;
  for (auto& sub : m.modules(/*include_self=*/true)) {
    torch::Tensor w, b;
    if (auto* l = sub->as<nn::Linear>()) w = l->weight, b = l->bias;
    else if (auto* c = sub->as<nn::Conv1d>()) w = c->weight, b = c->bias;
    else if (auto* t = sub->as<nn::ConvTranspose1d>()) w = t->weight, b = t->bias;
    else continue;
    nn::init::xavier_normal_(w);
    if (b.defined()) b.zero_();
  }
}

torch::Tensor contrastive_loss(const torch::Tensor& a, const torch::Tensor& b,
                               const torch::Tensor& label, double margin) {
  // F.pairwise_distance adds eps = 1e-6 to the difference.
  const auto d = (a - b + 1e-6).norm(2, -1);
  return ((1 - label) * d.pow(2) + label * torch::clamp(margin - d, 0.0).pow(2)).mean();
}

void EvaluatorTrainOptions::validate() const {
  if (data.empty()) throw Error("evaluator training: no dataset folder given");
  set.validate();
  auto positive = [](double v, const char* name) {
    if (!(v > 0)) throw Error(fmt::format("evaluator training: {} must be > 0, got {}", name, v));
  };
  if (decomp_iters < 0 || match_iters < 0)
    throw Error(fmt::format("evaluator training: iterations must be >= 0, got {} and {}",
                            decomp_iters, match_iters));
  positive(static_cast<double>(decomp_batch), "decomp_batch");
  if (window < 8 || window % 4 || window > set.min_frames)
    throw Error(fmt::format(
        "evaluator training: window must be a multiple of 4 in [8, min_frames = {}], got {}",
        set.min_frames, window));
  positive(decomp_lr, "decomp_lr");
  positive(lr, "lr");
  positive(margin, "margin");
  positive(clip_norm, "clip_norm");
  if (!(dropout >= 0 && dropout < 1))
    throw Error(fmt::format("evaluator training: dropout must be in [0, 1), got {}", dropout));
  positive(static_cast<double>(log_every), "log_every");
}

namespace {

void say(const EvaluatorTrainOptions& o, const std::string& s) {
  if (o.progress) o.progress(s);
}

// Uniform integer in [0, n), independent of the standard library's distributions.
int64_t below(std::mt19937_64& rng, int64_t n) {
  const uint64_t un = static_cast<uint64_t>(n);
  const uint64_t limit = UINT64_MAX - UINT64_MAX % un;
  uint64_t v;
  do v = rng(); while (v >= limit);
  return static_cast<int64_t>(v % un);
}

// Random normalized windows [B, W, D] from the clips (a clip drawn uniformly, then a start).
torch::Tensor sample_windows(const std::vector<bipo::EvalClip>& clips, const motion::Normalizer& norm,
                             int64_t batch, int64_t window, std::mt19937_64& rng) {
  const int64_t d = clips[0].features.dim(1);
  auto out = torch::empty({batch, window, d});
  float* p = out.data_ptr<float>();
  for (int64_t b = 0; b < batch; ++b) {
    const auto& c = clips[below(rng, static_cast<int64_t>(clips.size()))];
    const int64_t start = below(rng, c.features.dim(0) - window + 1);
    for (int64_t t = 0; t < window; ++t)
      for (int64_t k = 0; k < d; ++k)
        p[(b * window + t) * d + k] =
            (c.features.data[(start + t) * d + k] - norm.mean.data[k]) / norm.std.data[k];
  }
  return out;
}

}  // namespace

EvaluatorTrainResult train_evaluator(const EvaluatorTrainOptions& opt,
                                     const motion::Normalizer& norm, bipo::DistGroup* dist) {
  opt.validate();
  torch::manual_seed(opt.seed);
  const int rank = dist ? dist->rank() : 0, world = dist ? dist->world_size() : 1;
  std::mt19937_64 rng(opt.seed);
  bipo::EvalSetOptions set = opt.set;
  set.split = opt.split;
  const int64_t dim_pose = norm.mean.numel();
  const auto clips = bipo::load_eval_clips(opt.data, set, dim_pose);
  say(opt, fmt::format("evaluator training: {} training items", clips.size()));

  // Word vectors: the user's, or a learned table over the training vocabulary.
  EvaluatorTrainResult res;
  motion::WordVectors wv;
  std::map<std::string, int64_t> vocab_index;
  bipo::EvaluatorConfig cfg = opt.sizes;
  cfg.dim_pose = dim_pose;
  if (!opt.glove_dir.empty()) {
    wv = motion::WordVectors::load(opt.glove_dir, opt.glove_prefix);
    cfg.dim_word = wv.dim();
  } else {
    std::set<std::string> words = {"sos", "eos", "unk"};
    for (const auto& c : clips)
      for (const auto& cap : c.captions)
        for (const auto& t : cap.tokens) words.insert(motion::token_word(t));
    res.vocab.assign(words.begin(), words.end());
    for (size_t i = 0; i < res.vocab.size(); ++i) vocab_index[res.vocab[i]] = static_cast<int64_t>(i);
    // GloVe rows have a per-dimension spread of about 0.4.
    res.word_vectors = 0.4 * torch::randn({static_cast<int64_t>(res.vocab.size()), cfg.dim_word});
    res.word_vectors.set_requires_grad(true);
    // Membership decides the POS one-hots (OOV words get OTHER); the vectors come from the table.
    wv = motion::WordVectors(motion::FloatArray({static_cast<int64_t>(res.vocab.size()), 1}), res.vocab);
    say(opt, fmt::format("evaluator training: learning {}-d vectors for {} words", cfg.dim_word,
                         res.vocab.size()));
  }
  cfg.validate();
  res.evaluator = bipo::Evaluator(cfg);
  auto& ev = res.evaluator;
  init_t2m_weights(*ev);

  // Stage 1: the movement auto-encoder.
  MovementConvDecoder dec(cfg.dim_movement_latent, cfg.dim_movement_enc_hidden, cfg.dim_pose);
  init_t2m_weights(*dec);
  for (auto& sub : ev->modules(/*include_self=*/false))
    if (auto* d = sub->as<nn::Dropout>()) d->options.p(opt.dropout);
  if (dist) {
    // The ranks agree on the recipe and the data before the first step.
    uint64_t h = bipo::fnv1a64("", 0);
    for (const auto& c : clips) {
      h = bipo::fnv1a64(c.features.data.data(), c.features.data.size() * sizeof(float), h);
      for (const auto& cap : c.captions) h = bipo::fnv1a64(cap.text.data(), cap.text.size(), h);
    }
    const nlohmann::json fp = {
        {"split", opt.split}, {"glove", !opt.glove_dir.empty()}, {"glove_prefix", opt.glove_prefix},
        {"sizes", {cfg.dim_word, cfg.dim_pos_ohot, cfg.dim_text_hidden, cfg.dim_coemb_hidden,
                   cfg.dim_movement_enc_hidden, cfg.dim_movement_latent, cfg.dim_motion_hidden}},
        {"batch_size", set.batch_size}, {"decomp_iters", opt.decomp_iters}, {"decomp_batch", opt.decomp_batch},
        {"window", opt.window}, {"decomp_lr", opt.decomp_lr}, {"lambda_sparsity", opt.lambda_sparsity},
        {"lambda_smooth", opt.lambda_smooth}, {"match_iters", opt.match_iters}, {"lr", opt.lr},
        {"margin", opt.margin}, {"clip_norm", opt.clip_norm}, {"dropout", opt.dropout}, {"seed", opt.seed},
        {"clips", clips.size()}, {"data", fmt::format("{:016x}", h)}};
    bipo::check_same_config(*dist, fp.dump(), "evaluator training config");
    torch::NoGradGuard ng;
    std::vector<torch::Tensor> all = ev->parameters();
    for (auto& p : dec->parameters()) all.push_back(p);
    if (res.word_vectors.defined()) all.push_back(res.word_vectors);
    dist->broadcast(all);  // every replica starts from rank 0's weights
    // Dropout alone draws from a per-rank stream; rank 0 keeps the one-process stream.
    if (rank) torch::manual_seed(opt.seed + 1000003ULL * static_cast<uint64_t>(rank));
  }
  {
    std::vector<torch::Tensor> params = ev->movement_encoder->parameters();
    for (auto& p : dec->parameters()) params.push_back(p);
    torch::optim::Adam adam(params, torch::optim::AdamOptions(opt.decomp_lr));
    ev->movement_encoder->train();
    double acc = 0.0;
    for (int64_t it = 0; it < opt.decomp_iters; ++it) {
      // Every rank draws the whole global batch from the one stream and trains on its rows.
      const auto [r0, r1] = bipo::rank_slice(opt.decomp_batch, rank, world);
      const auto x = sample_windows(clips, norm, opt.decomp_batch, opt.window, rng).narrow(0, r0, r1 - r0);
      adam.zero_grad();
      torch::Tensor loss_rec = torch::zeros({});
      if (r1 > r0) {
        const auto z = ev->movement_encoder->forward(x.narrow(2, 0, cfg.dim_pose - 4));
        const auto rec = dec->forward(z);
        loss_rec = torch::l1_loss(rec, x);
        const auto loss = loss_rec + opt.lambda_sparsity * z.abs().mean() +
                          opt.lambda_smooth * torch::l1_loss(z.narrow(1, 1, z.size(1) - 1),
                                                             z.narrow(1, 0, z.size(1) - 1));
        loss.backward();
      }
      if (dist) {
        std::vector<double> stats = {loss_rec.item<double>()};
        bipo::all_reduce_gradients(*dist, params, static_cast<double>(r1 - r0) / static_cast<double>(opt.decomp_batch),
                                   stats, fmt::format("the auto-encoder's gradient all-reduce of iteration {}", it + 1));
        loss_rec = torch::tensor(stats[0], torch::kDouble);
      }
      adam.step();
      acc += loss_rec.item<double>();
      if ((it + 1) % opt.log_every == 0 || it + 1 == opt.decomp_iters) {
        const int64_t n = (it + 1) % opt.log_every ? (it + 1) % opt.log_every : opt.log_every;
        res.last_rec_loss = acc / static_cast<double>(n);
        acc = 0.0;
        say(opt, fmt::format("movement auto-encoder: iter {}/{}: L1 {:.5f}", it + 1,
                             opt.decomp_iters, res.last_rec_loss));
      }
    }
  }
  ev->movement_encoder->eval();
  for (auto& p : ev->movement_encoder->parameters()) p.set_requires_grad(false);

  // Stage 2: text-motion matching.
  std::vector<torch::Tensor> text_params = ev->text_encoder->parameters();
  if (res.word_vectors.defined()) text_params.push_back(res.word_vectors);
  torch::optim::Adam opt_text(text_params, torch::optim::AdamOptions(opt.lr));
  torch::optim::Adam opt_motion(ev->motion_encoder->parameters(), torch::optim::AdamOptions(opt.lr));
  ev->text_encoder->train();
  ev->motion_encoder->train();
  std::vector<bipo::EvalBatch> epoch;
  size_t next = 0;
  double acc = 0.0, acc_pos = 0.0, acc_neg = 0.0;
  for (int64_t it = 0; it < opt.match_iters; ++it) {
    if (next >= epoch.size()) {
      epoch = bipo::sample_eval_epoch(clips, norm, wv, set, rng);
      next = 0;
    }
    const auto& b = epoch[next++];
    const int64_t bs = b.motions.size(0);
    const auto [r0, r1] = bipo::rank_slice(bs, rank, world);
    const int64_t nl = r1 - r0;  // this rank's rows of the batch
    torch::Tensor word_embs = b.word_embs.narrow(0, r0, nl);
    if (res.word_vectors.defined()) {
      auto idx = torch::empty({nl, static_cast<int64_t>(b.tokens[0].size())}, torch::kInt64);
      auto* ip = idx.data_ptr<int64_t>();
      for (int64_t i = r0; i < r1; ++i)
        for (size_t s = 0; s < b.tokens[i].size(); ++s) {
          auto f = vocab_index.find(motion::token_word(b.tokens[i][s]));
          *ip++ = f == vocab_index.end() ? vocab_index.at("unk") : f->second;
        }
      word_embs = res.word_vectors.index_select(0, idx.view(-1)).view({nl, idx.size(1), cfg.dim_word});
    }
    torch::Tensor motion_emb, text_emb;
    if (nl > 0) {
      torch::Tensor movements;
      {
        torch::NoGradGuard no_grad;
        movements = ev->movement_encoder->forward(b.motions.narrow(0, r0, nl).narrow(2, 0, cfg.dim_pose - 4));
      }
      motion_emb = ev->motion_encoder->forward(movements,
                                               torch::div(b.m_lens.narrow(0, r0, nl), cfg.unit_length, "floor"));
      text_emb = ev->text_encoder->forward(word_embs, b.pos_ohot.narrow(0, r0, nl), b.sent_lens.narrow(0, r0, nl));
    } else {
      motion_emb = text_emb = torch::zeros({0, cfg.dim_coemb_hidden});
    }
    if (dist) {  // the whole batch's embeddings, this rank's rows still differentiable
      motion_emb = bipo::all_gather_rows(*dist, motion_emb, bs);
      text_emb = bipo::all_gather_rows(*dist, text_emb, bs);
    }
    const auto loss_pos = contrastive_loss(text_emb, motion_emb, torch::zeros({bs}), opt.margin);
    // Mismatched pairs by a cyclic shift. T2M draws the shift from [0, B-2], so a shift of 0
    // (negatives equal to the positives) can occur; we draw it from [1, B-1].
    const int64_t shift = 1 + below(rng, bs - 1);
    const auto shifted = torch::roll(motion_emb, -shift, 0);
    const auto loss_neg = contrastive_loss(text_emb, shifted, torch::ones({bs}), opt.margin);
    const auto loss = loss_pos + loss_neg;
    opt_text.zero_grad();
    opt_motion.zero_grad();
    if (loss.requires_grad()) loss.backward();
    if (dist) {  // every rank holds the whole batch's loss: sum the ranks' parts of its gradient
      std::vector<torch::Tensor> all = text_params;
      for (auto& p : ev->motion_encoder->parameters()) all.push_back(p);
      std::vector<double> none;
      bipo::all_reduce_gradients(*dist, all, 1.0, none,
                                 fmt::format("the matching gradient all-reduce of iteration {}", it + 1));
    }
    nn::utils::clip_grad_norm_(text_params, opt.clip_norm);
    nn::utils::clip_grad_norm_(ev->motion_encoder->parameters(), opt.clip_norm);
    opt_text.step();
    opt_motion.step();
    acc += loss.item<double>();
    acc_pos += loss_pos.item<double>();
    acc_neg += loss_neg.item<double>();
    if ((it + 1) % opt.log_every == 0 || it + 1 == opt.match_iters) {
      const int64_t n = (it + 1) % opt.log_every ? (it + 1) % opt.log_every : opt.log_every;
      res.last_match_loss = acc / static_cast<double>(n);
      say(opt, fmt::format("text-motion matching: iter {}/{}: loss {:.4f} (pos {:.4f}, neg {:.4f})",
                           it + 1, opt.match_iters, res.last_match_loss, acc_pos / n, acc_neg / n));
      acc = acc_pos = acc_neg = 0.0;
    }
  }
  ev->eval();
  for (auto& p : ev->parameters()) p.set_requires_grad(false);
  if (res.word_vectors.defined()) res.word_vectors = res.word_vectors.detach();
  return res;
}

}  // namespace bipo_train

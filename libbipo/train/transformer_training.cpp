#include "bipo_train/transformer_training.h"

#include <fmt/format.h>

#include <cmath>
#include <cstdio>
#include <cstring>

#include "bipo_train/checkpoint.h"
#include "bipo/error.h"

namespace bipo {

void TransformerTrainOptions::validate() const {
  auto unit = [](const char* name, double v, bool open_low) {
    if (!(open_low ? v > 0.0 : v >= 0.0) || !(v <= 1.0))
      throw Error(fmt::format("training: {} must be in {}0, 1], got {}", name, open_low ? "(" : "[", v));
  };
  unit("occlusion_prob", occlusion_prob, false);
  unit("lambda", lambda, false);
  unit("bi_mask_min", bi_mask_min, false);
  unit("bi_mask_max", bi_mask_max, false);
  unit("pkeep", pkeep, true);
  if (bi_mask_min > bi_mask_max)
    throw Error(fmt::format("training: bi_mask_min {} is above bi_mask_max {}", bi_mask_min, bi_mask_max));
  if (!(lr > 0.0)) throw Error(fmt::format("training: lr must be > 0, got {}", lr));
  if (!(beta1 >= 0.0 && beta1 < 1.0) || !(beta2 >= 0.0 && beta2 < 1.0))
    throw Error(fmt::format("training: betas must be in [0, 1), got ({}, {})", beta1, beta2));
  if (!(weight_decay >= 0.0)) throw Error(fmt::format("training: weight_decay must be >= 0, got {}", weight_decay));
  if (!(gamma > 0.0)) throw Error(fmt::format("training: gamma must be > 0, got {}", gamma));
  if (micro_batch < 0) throw Error(fmt::format("training: micro_batch must be >= 0, got {}", micro_batch));
  for (size_t i = 1; i < milestones.size(); ++i)
    if (milestones[i] <= milestones[i - 1])
      throw Error(fmt::format("training: milestones must increase, got {} after {}", milestones[i], milestones[i - 1]));
}

torch::Tensor part_token_loss(const torch::Tensor& logits, const torch::Tensor& targets) {
  const int64_t T = targets.size(1);
  auto ce = torch::nn::functional::cross_entropy(
      logits.permute({0, 2, 1}), targets,
      torch::nn::functional::CrossEntropyFuncOptions().ignore_index(kPadId).reduction(torch::kNone));  // [B, T]
  auto num = ce.ne(0).sum(1).to(torch::kFloat);
  auto weight = static_cast<double>(T) / num;  // inf where every position is PAD or 0 (as the code)
  return (ce.mean(1) * weight).mean();
}

TransformerTrainer::TransformerTrainer(BipoTransformer model, TransformerTrainOptions opts)
    : model_(std::move(model)), opts_(std::move(opts)), gen_(at::detail::createCPUGenerator(opts_.seed)) {
  opts_.validate();
  optimizer_ = std::make_unique<torch::optim::AdamW>(
      model_->parameters(), torch::optim::AdamWOptions(opts_.lr)
                                .betas({opts_.beta1, opts_.beta2})
                                .weight_decay(opts_.weight_decay));
}

double TransformerTrainer::current_lr() const {
  int64_t passed = 0;
  for (auto m : opts_.milestones)
    if (iteration_ >= m) ++passed;
  return opts_.lr * std::pow(opts_.gamma, static_cast<double>(passed));
}

torch::Generator TransformerTrainer::draws(uint64_t base, int64_t step, int64_t row, uint64_t stream) const {
  // SplitMix64 over (base, step, row, stream): independent streams per draw site.
  uint64_t z = base;
  for (uint64_t v : {static_cast<uint64_t>(step), static_cast<uint64_t>(row), stream}) {
    z += 0x9e3779b97f4a7c15ULL * (v + 1);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    z ^= z >> 31;
  }
  return at::detail::createCPUGenerator(z);
}

torch::Tensor TransformerTrainer::corrupt(const torch::Tensor& targets, int64_t first_sample) {
  auto input = targets.narrow(2, 0, targets.size(2) - 1);
  if (opts_.pkeep >= 1.0) return input.clone();
  auto keep = torch::empty(input.sizes(), torch::kBool);
  for (int64_t b = 0; b < input.size(0); ++b) {
    auto g = draws(opts_.seed, iteration_, first_sample + b, 1);
    keep[b].copy_(torch::rand({input.size(1), input.size(2)}, g).lt(opts_.pkeep));  // bernoulli(pkeep), per part
  }
  return torch::where(keep, input, torch::full_like(input, kMaskId));
}

std::pair<torch::Tensor, torch::Tensor> TransformerTrainer::bi_mask(const torch::Tensor& ids, int64_t first_sample) {
  return bi_mask_seeded(ids, opts_.seed, iteration_, first_sample);
}

std::pair<torch::Tensor, torch::Tensor> TransformerTrainer::bi_mask_seeded(const torch::Tensor& ids, uint64_t base,
                                                                           int64_t step, int64_t first_sample) {
  const int64_t B = ids.size(0), t = ids.size(2);
  auto visible = torch::ones(ids.sizes(), torch::kBool);
  for (int64_t b = 0; b < B; ++b) {
    auto g = draws(base, step, first_sample + b, 2);
    auto u = torch::rand({kNumParts}, g, torch::kDouble);
    auto u_acc = u.accessor<double, 1>();
    for (int p = 0; p < kNumParts; ++p) {
      const double r = opts_.bi_mask_min + (opts_.bi_mask_max - opts_.bi_mask_min) * u_acc[p];
      const int64_t n = static_cast<int64_t>(r * t);
      if (n == 0) continue;
      auto idx = torch::randperm(t, g, torch::kLong).narrow(0, 0, n);
      visible[b][p].index_fill_(0, idx, false);
    }
  }
  auto masked = ids.masked_fill(visible.logical_not(), kMaskId);
  return {masked, visible};
}

void TransformerTrainer::set_dist(std::shared_ptr<DistGroup> dist, int64_t global_batch) {
  dist_ = std::move(dist);
  global_batch_ = global_batch;
  if (!dist_) return;
  torch::NoGradGuard ng;
  std::vector<torch::Tensor> params;
  for (auto& p : model_->parameters()) params.push_back(p);
  for (auto& b : model_->buffers()) params.push_back(b);
  dist_->broadcast(params);
}

TransformerStepStats TransformerTrainer::step(const TransformerBatch& batch) {
  const auto& cfg = model_->config();
  if (batch.targets.dim() != 3 || batch.targets.size(1) != kNumParts || batch.targets.size(2) != cfg.block_size)
    throw Error(fmt::format("training: targets must be [B, 6, {}], got {}", cfg.block_size, shape_of(batch.targets)));
  model_->train();
  for (auto& g : optimizer_->param_groups()) static_cast<torch::optim::AdamWOptions&>(g.options()).lr(current_lr());
  const int64_t B = batch.targets.size(0);
  const int64_t chunk = opts_.micro_batch > 0 ? std::min(opts_.micro_batch, B) : B;
  optimizer_->zero_grad();
  double sum = 0, sum_ar = 0, sum_bi = 0;
  for (int64_t r0 = 0; r0 < B; r0 += chunk) {
    const int64_t n = std::min(chunk, B - r0);
    const bool whole = n == B;
    const auto targets = whole ? batch.targets : batch.targets.narrow(0, r0, n);
    const auto clip = whole ? batch.clip : batch.clip.narrow(0, r0, n);
    ForwardOptions fo;
    fo.occlusion_prob = opts_.occlusion ? opts_.occlusion_prob : 0.0;
    // One occlusion choice per global batch: every chunk's AR pass starts the stream afresh and
    // its bidirectional pass continues it, as a single pass over the whole batch does.
    fo.generator = draws(opts_.seed, iteration_, -1, 3);
    const auto input = corrupt(targets, batch.first_sample + r0);  // [n, 6, 50], the same for both passes
    const auto ar = model_->forward_ar(input, clip, fo);
    std::vector<torch::Tensor> bi;
    if (opts_.bidirectional) {
      auto [masked, visible] = bi_mask(input, batch.first_sample + r0);
      bi = model_->forward_bi(masked, clip, visible, fo);
    }
    torch::Tensor loss_ar = torch::zeros({}), loss_bi = torch::zeros({});
    for (int p = 0; p < kNumParts; ++p) {
      const auto tgt = targets.select(1, p);
      loss_ar = loss_ar + part_token_loss(ar[p], tgt);
      if (opts_.bidirectional) loss_bi = loss_bi + part_token_loss(bi[p].narrow(1, 1, tgt.size(1)), tgt);
    }
    auto loss = opts_.bidirectional ? (1.0 - opts_.lambda) * loss_ar + opts_.lambda * loss_bi : loss_ar;
    // The batch loss is a mean over rows: each chunk's mean counts with its share of the rows.
    const double w = static_cast<double>(n) / static_cast<double>(B);
    if (whole) loss.backward();
    else (loss * w).backward();
    sum += loss.item<double>() * w;
    sum_ar += loss_ar.item<double>() * w;
    sum_bi += loss_bi.item<double>() * w;
  }
  TransformerStepStats s;
  s.loss = sum, s.loss_ar = sum_ar, s.loss_bi = sum_bi;
  if (dist_) {
    // The global batch mean: each rank's mean weighted by its share of the rows, summed.
    std::vector<double> stats = {s.loss, s.loss_ar, s.loss_bi};
    all_reduce_gradients(*dist_, model_->parameters(),
                         static_cast<double>(batch.targets.size(0)) / static_cast<double>(global_batch_), stats,
                         fmt::format("the gradient all-reduce of step {}", iteration_ + 1));
    s.loss = stats[0], s.loss_ar = stats[1], s.loss_bi = stats[2];
  }
  optimizer_->step();
  ++iteration_;
  s.lr = current_lr();
  return s;
}

TransformerStepStats TransformerTrainer::evaluate(const TransformerBatch& batch, uint64_t seed) {
  const auto& cfg = model_->config();
  if (batch.targets.dim() != 3 || batch.targets.size(1) != kNumParts || batch.targets.size(2) != cfg.block_size)
    throw Error(fmt::format("validation: targets must be [B, 6, {}], got {}", cfg.block_size, shape_of(batch.targets)));
  torch::NoGradGuard no_grad;
  const bool was_training = model_->is_training();
  model_->eval();
  ForwardOptions fo;  // no occlusion
  const auto input = batch.targets.narrow(2, 0, batch.targets.size(2) - 1);
  const auto ar = model_->forward_ar(input, batch.clip, fo);
  std::vector<torch::Tensor> bi;
  if (opts_.bidirectional) {
    auto [masked, visible] = bi_mask_seeded(input, seed, 0, batch.first_sample);
    bi = model_->forward_bi(masked, batch.clip, visible, fo);
  }
  double l_ar = 0, l_bi = 0;
  for (int p = 0; p < kNumParts; ++p) {
    const auto tgt = batch.targets.select(1, p);
    l_ar += part_token_loss(ar[p], tgt).item<double>();
    if (opts_.bidirectional) l_bi += part_token_loss(bi[p].narrow(1, 1, tgt.size(1)), tgt).item<double>();
  }
  if (was_training) model_->train();
  TransformerStepStats s;
  s.loss_ar = l_ar;
  s.loss_bi = l_bi;
  s.loss = opts_.bidirectional ? (1.0 - opts_.lambda) * l_ar + opts_.lambda * l_bi : l_ar;
  s.lr = current_lr();
  return s;
}

void TransformerTrainer::save_state(const std::string& path, const std::string& extra) const {
  torch::serialize::OutputArchive ar;
  ar.write("format", torch::tensor(1, torch::kInt64));
  ar.write("iteration", torch::tensor(iteration_, torch::kInt64));
  ar.write("generator", gen_.get_state());
  ar.write("default_generator", at::detail::getDefaultCPUGenerator().get_state());
  auto bytes = torch::empty({static_cast<int64_t>(extra.size())}, torch::kUInt8);
  if (!extra.empty()) std::memcpy(bytes.data_ptr(), extra.data(), extra.size());
  ar.write("extra", bytes);
  torch::serialize::OutputArchive opt_ar;
  optimizer_->save(opt_ar);
  ar.write("optimizer", opt_ar);
  bipo_train::save_state_archive(ar, path);  // bipo_train/checkpoint.h
}

std::string TransformerTrainer::load_state(const std::string& path) {
  try {
    torch::serialize::InputArchive ar;
    ar.load_from(path);
    torch::Tensor fmt_t, it_t, gen_t, dgen_t, extra_t;  // fresh tensors: reads resize in place
    ar.read("format", fmt_t);
    if (fmt_t.item<int64_t>() != 1)
      throw Error(fmt::format("Unsupported transformer training state version {}.", fmt_t.item<int64_t>()));
    ar.read("iteration", it_t);
    ar.read("generator", gen_t);
    ar.read("default_generator", dgen_t);
    ar.read("extra", extra_t);
    torch::serialize::InputArchive opt_ar;
    ar.read("optimizer", opt_ar);
    optimizer_->load(opt_ar);
    iteration_ = it_t.item<int64_t>();
    gen_.set_state(gen_t);
    at::Generator default_gen = at::detail::getDefaultCPUGenerator();
    default_gen.set_state(dgen_t);
    extra_t = extra_t.contiguous();
    return std::string(static_cast<const char*>(extra_t.data_ptr()), static_cast<size_t>(extra_t.numel()));
  } catch (const Error& e) {
    throw Error(fmt::format("'{}': {}", path, e.what()));
  } catch (const c10::Error& e) {
    throw Error(fmt::format("'{}': not a transformer training state ({})", path, e.what_without_backtrace()));
  }
}

}  // namespace bipo

#include "bipo_train/transformer_training.h"

#include <fmt/format.h>

#include <cmath>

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

torch::Tensor TransformerTrainer::corrupt(const torch::Tensor& targets) {
  auto input = targets.narrow(2, 0, targets.size(2) - 1);
  if (opts_.pkeep >= 1.0) return input.clone();
  auto keep = torch::rand(input.sizes(), gen_).lt(opts_.pkeep);  // bernoulli(pkeep), per part
  return torch::where(keep, input, torch::full_like(input, kMaskId));
}

std::pair<torch::Tensor, torch::Tensor> TransformerTrainer::bi_mask(const torch::Tensor& ids) {
  const int64_t B = ids.size(0), t = ids.size(2);
  auto visible = torch::ones(ids.sizes(), torch::kBool);
  auto u = torch::rand({B, kNumParts}, gen_, torch::kDouble);
  auto u_acc = u.accessor<double, 2>();
  for (int64_t b = 0; b < B; ++b)
    for (int p = 0; p < kNumParts; ++p) {
      const double r = opts_.bi_mask_min + (opts_.bi_mask_max - opts_.bi_mask_min) * u_acc[b][p];
      const int64_t n = static_cast<int64_t>(r * t);
      if (n == 0) continue;
      auto idx = torch::randperm(t, gen_, torch::kLong).narrow(0, 0, n);
      visible[b][p].index_fill_(0, idx, false);
    }
  auto masked = ids.masked_fill(visible.logical_not(), kMaskId);
  return {masked, visible};
}

TransformerStepStats TransformerTrainer::step(const TransformerBatch& batch) {
  const auto& cfg = model_->config();
  if (batch.targets.dim() != 3 || batch.targets.size(1) != kNumParts || batch.targets.size(2) != cfg.block_size)
    throw Error(fmt::format("training: targets must be [B, 6, {}], got {}", cfg.block_size, shape_of(batch.targets)));
  model_->train();
  for (auto& g : optimizer_->param_groups()) static_cast<torch::optim::AdamWOptions&>(g.options()).lr(current_lr());
  ForwardOptions fo;
  fo.occlusion_prob = opts_.occlusion ? opts_.occlusion_prob : 0.0;
  fo.generator = gen_;
  const auto input = corrupt(batch.targets);  // [B, 6, 50], the same for both passes
  const auto ar = model_->forward_ar(input, batch.clip, fo);
  std::vector<torch::Tensor> bi;
  if (opts_.bidirectional) {
    auto [masked, visible] = bi_mask(input);
    bi = model_->forward_bi(masked, batch.clip, visible, fo);
  }
  torch::Tensor loss_ar = torch::zeros({}), loss_bi = torch::zeros({});
  for (int p = 0; p < kNumParts; ++p) {
    const auto tgt = batch.targets.select(1, p);
    loss_ar = loss_ar + part_token_loss(ar[p], tgt);
    if (opts_.bidirectional) loss_bi = loss_bi + part_token_loss(bi[p].narrow(1, 1, tgt.size(1)), tgt);
  }
  auto loss = opts_.bidirectional ? (1.0 - opts_.lambda) * loss_ar + opts_.lambda * loss_bi : loss_ar;
  optimizer_->zero_grad();
  loss.backward();
  optimizer_->step();
  ++iteration_;
  TransformerStepStats s;
  s.loss = loss.item<double>();
  s.loss_ar = loss_ar.item<double>();
  s.loss_bi = loss_bi.item<double>();
  s.lr = current_lr();
  return s;
}

}  // namespace bipo

#include "bipo_train/vq_trainer.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "bipo/convert.h"
#include "bipo/error.h"
#include "bipo_train/checkpoint.h"
#include "motion/core/features.h"
#include "motion/eval/metrics.h"
#include "motion/io/file.h"

namespace bipo_train {

using bipo::Error;

void VQTrainOptions::validate() const {
  auto bad = [](const char* f, const std::string& v, const char* rule) {
    throw Error(fmt::format("VQ training options: {} = {}: {}", f, v, rule));
  };
  if (batch_size < 1) bad("batch_size", std::to_string(batch_size), "must be >= 1");
  if (window < 4 || window % 4) bad("window", std::to_string(window), "must be a positive multiple of 4");
  if (warmup < 0) bad("warmup", std::to_string(warmup), "must be >= 0");
  if (iterations < 0) bad("iterations", std::to_string(iterations), "must be >= 0");
  if (!(lr > 0) || !std::isfinite(lr)) bad("lr", fmt::format("{}", lr), "must be > 0");
  for (size_t i = 0; i < milestones.size(); ++i)
    if (milestones[i] < 1 || (i && milestones[i] <= milestones[i - 1]))
      bad("milestones", fmt::format("{}", fmt::join(milestones, ",")), "must be increasing and >= 1");
  if (!(gamma > 0) || gamma > 1) bad("gamma", fmt::format("{}", gamma), "must be in (0, 1]");
  if (weight_decay < 0) bad("weight_decay", fmt::format("{}", weight_decay), "must be >= 0");
  if (!(beta1 >= 0 && beta1 < 1)) bad("beta1", fmt::format("{}", beta1), "must be in [0, 1)");
  if (!(beta2 >= 0 && beta2 < 1)) bad("beta2", fmt::format("{}", beta2), "must be in [0, 1)");
  if (commit < 0) bad("commit", fmt::format("{}", commit), "must be >= 0");
  if (vel < 0) bad("vel", fmt::format("{}", vel), "must be >= 0");
  if (!(traj >= 0) || !std::isfinite(traj)) bad("traj", fmt::format("{}", traj), "must be >= 0");
  if (recon != "l1_smooth" && recon != "l1" && recon != "l2")
    bad("recon", recon, "must be l1_smooth, l1 or l2");
  for (size_t i = 0; i < parts.size(); ++i)
    for (size_t k = 0; k < i; ++k)
      if (parts[i] == parts[k]) bad("parts", fmt::format("{}", fmt::join(parts, ",")), "names a part twice");
}

nlohmann::json VQTrainOptions::to_json() const {
  nlohmann::json j = {{"batch_size", batch_size}, {"window", window}, {"warmup", warmup},
                      {"iterations", iterations}, {"lr", lr}, {"milestones", milestones},
                      {"gamma", gamma}, {"weight_decay", weight_decay}, {"beta1", beta1},
                      {"beta2", beta2}, {"commit", commit}, {"vel", vel}, {"recon", recon}, {"seed", seed}};
  if (traj != 0) j["traj"] = traj;  // absent: 0, as in files made before it existed
  if (!parts.empty()) {
    j["parts"] = parts;
    j["init"] = init;
    j["init_hash"] = init_hash;
  }
  return j;
}

VQTrainOptions VQTrainOptions::from_json(const nlohmann::json& j) {
  VQTrainOptions o;
  try {
    o.batch_size = j.at("batch_size");
    o.window = j.at("window");
    o.warmup = j.at("warmup");
    o.iterations = j.at("iterations");
    o.lr = j.at("lr");
    o.milestones = j.at("milestones").get<std::vector<int64_t>>();
    o.gamma = j.at("gamma");
    o.weight_decay = j.at("weight_decay");
    o.beta1 = j.at("beta1");
    o.beta2 = j.at("beta2");
    o.commit = j.at("commit");
    o.vel = j.at("vel");
    o.recon = j.at("recon");
    o.seed = j.at("seed");
    o.traj = j.value("traj", 0.0);
    if (j.contains("parts")) {  // a run that trained some parts (absent in older files: all)
      o.parts = j.at("parts").get<std::vector<std::string>>();
      o.init = j.at("init"), o.init_hash = j.at("init_hash");
    }
  } catch (const std::exception& e) {
    throw Error(fmt::format("VQ training options: {}", e.what()));
  }
  o.validate();
  return o;
}

VQTrainer::VQTrainer(bipo::Tokenizer& tok, VQTrainOptions opt)
    : tok_(tok), opt_(std::move(opt)), gen_(at::detail::createCPUGenerator(opt_.seed)) {
  opt_.validate();
  const auto& cfg = tok_.config();
  for (const auto& name : opt_.parts) {
    bool found = false;
    for (const auto& p : cfg.parts) found = found || p.name == name;
    if (!found) {
      std::vector<std::string> names;
      for (const auto& p : cfg.parts) names.push_back(p.name);
      throw Error(fmt::format("VQ training options: parts: the tokenizer has no part '{}' (its parts: {})", name,
                              fmt::join(names, ", ")));
    }
  }
  for (const auto& p : cfg.parts)
    trained_.push_back(opt_.parts.empty() || std::find(opt_.parts.begin(), opt_.parts.end(), p.name) != opt_.parts.end());
  // The trained parts' parameters, in the order of net->parameters() (the order of the
  // optimizer state of a run that trains every part).
  {
    std::set<const void*> mine;
    auto& vq = tok_.net()->vqvae;
    for (size_t p = 0; p < trained_.size(); ++p)
      if (trained_[p])
        for (const torch::nn::Module* m : {static_cast<torch::nn::Module*>(vq->enc[p].get()),
                                           static_cast<torch::nn::Module*>(vq->dec[p].get()),
                                           static_cast<torch::nn::Module*>(vq->quant[p].get())})
          for (const auto& t : m->parameters()) mine.insert(t.unsafeGetTensorImpl());
    for (auto& t : tok_.net()->parameters())
      if (mine.count(t.unsafeGetTensorImpl())) params_.push_back(t);
  }
  if (opt_.traj > 0) {
    // Which part holds feature dims 0-2 (the Root), and where: split a row of feature indices.
    const int64_t D = tok_.normalizer().dim();
    const auto where = tok_.split(torch::arange(D, torch::kFloat32).view({1, 1, D}).to(tok_.device()));
    for (size_t p = 0; p < where.size() && traj_part_ < 0; ++p) {
      const auto row = where[p].view({-1}).to(torch::kCPU);
      std::vector<int64_t> slots;
      for (int f = 0; f < 3; ++f)
        for (int64_t k = 0; k < row.size(0); ++k)
          if (row[k].item<float>() == static_cast<float>(f)) {
            slots.push_back(k);
            break;
          }
      if (slots.size() == 3) {
        traj_part_ = static_cast<int>(p);
        traj_slots_ = torch::tensor(slots, torch::kInt64).to(tok_.device());
      }
    }
    if (traj_part_ < 0) throw Error("VQ training options: traj: no part holds the root dims 0-2");
    const auto& n = tok_.normalizer();
    traj_mean_ = torch::tensor(std::vector<float>(n.mean.data.begin(), n.mean.data.begin() + 3)).to(tok_.device());
    traj_std_ = torch::tensor(std::vector<float>(n.std.data.begin(), n.std.data.begin() + 3)).to(tok_.device());
  }
  // Velocity dims (get_each_part_vel): Root 4..6; other parts the last 3 of every 12-value joint
  // block, foot contacts excluded.
  for (const auto& p : cfg.parts) {
    std::vector<int64_t> idx;
    if (p.name == "Root") {
      for (int64_t k = 4; k < std::min(7, p.input_dim); ++k) idx.push_back(k);
    } else {
      for (int64_t j = 0; j < p.input_dim / 12; ++j)
        for (int64_t k = 9; k < 12; ++k) idx.push_back(j * 12 + k);
    }
    vel_index_.push_back(torch::tensor(idx, torch::kInt64).to(tok_.device()));
  }
  optim_ = std::make_unique<torch::optim::AdamW>(
      params_, torch::optim::AdamWOptions(opt_.lr)
                                    .betas({opt_.beta1, opt_.beta2})
                                    .weight_decay(opt_.weight_decay));
}

int64_t VQTrainer::total_iterations() const {
  return std::max<int64_t>(opt_.warmup - 1, 0) + opt_.iterations;
}

double VQTrainer::lr_at(int64_t iteration) const {
  const int64_t n_warm = std::max<int64_t>(opt_.warmup - 1, 0);
  if (iteration <= n_warm)
    return opt_.lr * static_cast<double>(iteration + 1) / static_cast<double>(opt_.warmup + 1);
  // After the official warm-up loop the optimizer keeps its last warm-up lr; MultiStepLR then
  // multiplies it by gamma once each milestone has been passed.
  double lr = n_warm > 0 ? opt_.lr * static_cast<double>(n_warm + 1) / static_cast<double>(opt_.warmup + 1)
                         : opt_.lr;
  const int64_t i = iteration - n_warm;
  for (int64_t m : opt_.milestones)
    if (i > m) lr *= opt_.gamma;
  return lr;
}

torch::Tensor VQTrainer::recon_loss(const torch::Tensor& a, const torch::Tensor& b) const {
  if (opt_.recon == "l1") return torch::l1_loss(a, b);
  if (opt_.recon == "l2") return torch::mse_loss(a, b);
  return torch::smooth_l1_loss(a, b);
}

void VQTrainer::set_dist(std::shared_ptr<bipo::DistGroup> dist) {
  dist_ = std::move(dist);
  auto& net = tok_.net();
  for (auto& q : net->vqvae->quant)
    q->set_gather(dist_ ? std::function<torch::Tensor(const torch::Tensor&)>(
                              [d = dist_.get()](const torch::Tensor& x) { return d->all_gather_cat(x); })
                        : nullptr);
  if (!dist_) return;
  if (opt_.batch_size % dist_->world_size() != 0)
    throw Error(fmt::format("VQ training: --batch {} is not a multiple of the {} ranks", opt_.batch_size,
                            dist_->world_size()));
  torch::NoGradGuard ng;
  std::vector<torch::Tensor> state;
  for (auto& p : net->parameters()) state.push_back(p);
  for (auto& b : net->buffers()) state.push_back(b);
  dist_->broadcast(state);
  // The EMA accumulators (after a resume): every rank continues from rank 0's.
  for (auto& q : net->vqvae->quant) {
    auto ema = q->ema_state();
    std::vector<torch::Tensor> t;
    for (auto& [k, v] : ema)
      if (v.numel()) t.push_back(v);
    if (!t.empty()) {
      dist_->broadcast(t);
      q->set_ema_state(ema);
    }
  }
}

StepStats VQTrainer::step(const torch::Tensor& global_batch) {
  torch::Tensor batch = global_batch;
  if (dist_) {
    if (batch.size(0) % dist_->world_size() != 0)
      throw Error(fmt::format("train step: a batch of {} does not split over {} ranks", batch.size(0),
                              dist_->world_size()));
    const int64_t n = batch.size(0) / dist_->world_size();
    batch = batch.narrow(0, n * dist_->rank(), n);
    dist_->heartbeat(it_);
  }
  if (batch.dim() != 3 || batch.size(2) != tok_.normalizer().dim())
    throw Error(fmt::format("train step: expected windows [B, T, {}], got [{}]",
                            tok_.normalizer().dim(), fmt::join(batch.sizes(), ", ")));
  auto& net = tok_.net();
  net->train();
  StepStats s;
  s.iteration = ++it_;
  s.lr = lr_at(s.iteration);
  for (auto& g : optim_->param_groups())
    static_cast<torch::optim::AdamWOptions&>(g.options()).lr(s.lr);
  const auto parts = tok_.split(batch.to(tok_.device(), torch::kFloat32));
  auto out = net->forward(parts, &gen_, trained_);
  torch::Tensor l_rec = torch::zeros({}, batch.options().device(tok_.device()));
  torch::Tensor l_com = l_rec.clone(), l_vel = l_rec.clone();
  for (size_t p = 0; p < parts.size(); ++p) {
    if (!trained_[p]) continue;
    l_rec = l_rec + recon_loss(out.recon[p], parts[p]);
    l_com = l_com + out.commit[p];
    if (vel_index_[p].numel())
      l_vel = l_vel + recon_loss(out.recon[p].index_select(2, vel_index_[p]),
                                 parts[p].index_select(2, vel_index_[p]));
  }
  torch::Tensor l_traj = torch::zeros_like(l_rec);
  if (traj_part_ >= 0 && trained_[traj_part_]) {
    const auto path = [&](const torch::Tensor& x) {
      return root_trajectory(x.index_select(2, traj_slots_) * traj_std_ + traj_mean_);
    };
    l_traj = (path(out.recon[traj_part_]) - path(parts[traj_part_])).abs().mean();
  }
  const auto loss = l_rec + opt_.commit * l_com + opt_.vel * l_vel + opt_.traj * l_traj;
  optim_->zero_grad();
  loss.backward();
  s.loss = loss.item<double>();
  s.recon = l_rec.item<double>();
  s.commit = l_com.item<double>();
  s.vel = l_vel.item<double>();
  s.traj = l_traj.item<double>();
  if (dist_) {
    // Equal slices: the mean of the ranks' gradients is the gradient of the global mean.
    torch::NoGradGuard ng;
    const double w = 1.0 / dist_->world_size();
    std::vector<torch::Tensor> grads;
    for (auto& p : params_) {
      if (!p.grad().defined()) p.mutable_grad() = torch::zeros_like(p);
      p.mutable_grad().mul_(w);
      grads.push_back(p.mutable_grad());
    }
    auto stats = torch::tensor({s.loss * w, s.recon * w, s.commit * w, s.vel * w, s.traj * w}, torch::kDouble);
    grads.push_back(stats);
    dist_->all_reduce_sum(grads, fmt::format("the gradient all-reduce of step {}", s.iteration));
    s.loss = stats[0].item<double>(), s.recon = stats[1].item<double>();
    s.commit = stats[2].item<double>(), s.vel = stats[3].item<double>(), s.traj = stats[4].item<double>();
  }
  optim_->step();
  for (size_t p = 0; p < parts.size(); ++p) {
    s.perplexity.push_back(trained_[p] ? out.perplexity[p].item<double>() : NAN);
    s.codes_used.push_back(trained_[p] ? static_cast<int>(std::get<0>(at::_unique(out.indices[p])).numel()) : -1);
  }
  net->eval();
  return s;
}

torch::Tensor root_trajectory(const torch::Tensor& f) {
  if (f.dim() != 3 || f.size(2) < 3 || f.size(1) < 1)
    throw Error(fmt::format("root_trajectory: expected features [B, T, >= 3], got [{}]", fmt::join(f.sizes(), ", ")));
  const int64_t T = f.size(1);
  // recover_root: a_t = sum of the rotation velocities of frames < t (a half angle); frame t's
  // position adds frame t-1's linear velocity rotated by the inverse of (cos a_t, 0, sin a_t, 0).
  const auto prev = f.slice(1, 0, T - 1);
  const auto a = torch::cumsum(prev.select(2, 0), 1);
  const auto c = torch::cos(2 * a), s = torch::sin(2 * a);
  const auto vx = prev.select(2, 1), vz = prev.select(2, 2);
  const auto steps = torch::stack({vx * c - vz * s, vx * s + vz * c}, 2);
  return torch::cat({torch::zeros({f.size(0), 1, 2}, f.options()), torch::cumsum(steps, 1)}, 1);
}

ValStats validate_tokenizer(bipo::Tokenizer& tok, const std::vector<motion::FloatArray>& clips) {
  tok.net()->eval();
  ValStats v;
  std::vector<motion::FloatArray> cut;
  for (const auto& c : clips) {
    const int64_t T = c.dim(0) / tok.frames_per_token() * tok.frames_per_token();
    if (T < tok.frames_per_token()) continue;
    motion::FloatArray a({T, c.dim(1)});
    std::copy(c.data.begin(), c.data.begin() + T * c.dim(1), a.data.begin());
    cut.push_back(std::move(a));
  }
  if (cut.empty()) return v;
  const auto rec = tok.detokenize(tok.tokenize(cut));
  double l1 = 0, mpjpe = 0;
  motion::JointErrorStats poses;
  for (size_t i = 0; i < cut.size(); ++i) {
    const auto a = bipo::to_tensor(cut[i]).to(tok.device()), b = bipo::to_tensor(rec[i]).to(tok.device());
    l1 += (tok.normalize(a) - tok.normalize(b)).abs().mean().item<double>();
    const auto e = motion::joint_errors(motion::recover_joints(cut[i]), motion::recover_joints(rec[i]));
    mpjpe += e.global_mean() * 1000.0;  // this clip's mean over frames and joints
    poses += e;
  }
  v.n_clips = static_cast<int64_t>(cut.size());
  v.n_poses = poses.poses;
  v.feature_l1 = l1 / v.n_clips;
  v.mpjpe_mm = mpjpe / v.n_clips;
  v.mpjpe_aligned_mm = poses.aligned_mean() * 1000.0;
  return v;
}

ValStats VQTrainer::validate(const std::vector<motion::FloatArray>& clips) { return validate_tokenizer(tok_, clips); }

void VQTrainer::save_state(const std::string& path) const {
  torch::serialize::OutputArchive ar;
  ar.write("format", torch::tensor(1, torch::kInt64));
  ar.write("iteration", torch::tensor(it_, torch::kInt64));
  ar.write("generator", gen_.get_state());
  const auto& q = tok_.net()->vqvae->quant;
  for (size_t p = 0; p < q.size(); ++p)
    for (const auto& [k, t] : q[p]->ema_state())
      ar.write(fmt::format("ema.{}.{}", p, k), t.to(torch::kCPU));
  torch::serialize::OutputArchive opt_ar;
  optim_->save(opt_ar);
  ar.write("optimizer", opt_ar);
  save_state_archive(ar, path);  // bipo_train/checkpoint.h
}

void VQTrainer::load_state(const std::string& path) {
  try {
    torch::serialize::InputArchive ar;
    ar.load_from(path);
    // Every read gets a fresh tensor: reading into a defined one resizes it in place.
    torch::Tensor fmt_t, it_t, gen_t;
    ar.read("format", fmt_t);
    if (fmt_t.item<int64_t>() != 1)
      throw Error(fmt::format("Unsupported VQ training state version {}.", fmt_t.item<int64_t>()));
    ar.read("iteration", it_t);
    it_ = it_t.item<int64_t>();
    ar.read("generator", gen_t);
    gen_.set_state(gen_t);
    auto& q = tok_.net()->vqvae->quant;
    for (size_t p = 0; p < q.size(); ++p) {
      std::vector<std::pair<std::string, torch::Tensor>> s;
      for (const char* k : {"code_sum", "code_count", "initialized"}) {
        torch::Tensor v;
        ar.read(fmt::format("ema.{}.{}", p, k), v);
        s.emplace_back(k, v);
      }
      q[p]->set_ema_state(s);
    }
    torch::serialize::InputArchive opt_ar;
    ar.read("optimizer", opt_ar);
    optim_->load(opt_ar);
  } catch (const Error& e) {
    throw Error(fmt::format("loading training state '{}': {}", path, e.what()));
  } catch (const std::exception& e) {
    throw Error(fmt::format("loading training state '{}': {}", path, e.what()));
  }
}

namespace {

// Like every output, the plot is renamed into place when complete (a kill mid-write leaves the
// old one), and a failed write (a full disk) throws.
void write_png_atomic(const std::string& path, const cv::Mat& img) {
  std::vector<uchar> png;
  if (!cv::imencode(".png", img, png)) throw Error(fmt::format("'{}': cannot encode the PNG", path));
  motion::write_file_atomic(path, png.data(), png.size());
}

}  // namespace

void write_loss_plot(const std::string& path, const std::vector<std::array<double, 4>>& rows,
                     const std::array<std::string, 3>& labels) {
  const int W = 900, H = 500, L = 70, R = 70, T = 30, B = 50;
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  if (rows.empty()) {
    write_png_atomic(path, img);
    return;
  }
  double x0 = rows.front()[0], x1 = std::max(rows.back()[0], x0 + 1);
  double lo = 1e30, hi = -1e30, vlo = 1e30, vhi = -1e30;
  for (const auto& r : rows) {
    for (int k = 1; k <= 2; ++k)
      if (r[k] > 0 && std::isfinite(r[k])) lo = std::min(lo, std::log10(r[k])), hi = std::max(hi, std::log10(r[k]));
    if (std::isfinite(r[3])) vlo = std::min(vlo, r[3]), vhi = std::max(vhi, r[3]);
  }
  if (hi <= lo) hi = lo + 1;
  if (vhi <= vlo) vhi = vlo + 1;
  auto px = [&](double x) { return L + static_cast<int>((x - x0) / (x1 - x0) * (W - L - R)); };
  auto py = [&](double y) { return H - B - static_cast<int>((std::log10(y) - lo) / (hi - lo) * (H - T - B)); };
  auto pv = [&](double y) { return H - B - static_cast<int>((y - vlo) / (vhi - vlo) * (H - T - B)); };
  cv::rectangle(img, {L, T}, {W - R, H - B}, cv::Scalar(0, 0, 0));
  const cv::Scalar colors[] = {{200, 80, 30}, {30, 140, 30}};
  for (int k = 1; k <= 2; ++k)
    for (size_t i = 1; i < rows.size(); ++i)
      if (rows[i][k] > 0 && rows[i - 1][k] > 0)
        cv::line(img, {px(rows[i - 1][0]), py(rows[i - 1][k])}, {px(rows[i][0]), py(rows[i][k])},
                 colors[k - 1], 1, cv::LINE_AA);
  cv::Point prev(-1, -1);
  for (const auto& r : rows)
    if (std::isfinite(r[3])) {
      const cv::Point p(px(r[0]), pv(r[3]));
      cv::circle(img, p, 3, cv::Scalar(30, 30, 200), -1, cv::LINE_AA);
      if (prev.x >= 0) cv::line(img, prev, p, cv::Scalar(30, 30, 200), 1, cv::LINE_AA);
      prev = p;
    }
  auto text = [&](const std::string& s, cv::Point at, cv::Scalar c) {
    cv::putText(img, s, at, cv::FONT_HERSHEY_SIMPLEX, 0.45, c, 1, cv::LINE_AA);
  };
  text(labels[0], {L + 10, T + 18}, colors[0]);
  text(labels[1], {L + 60, T + 18}, colors[1]);
  text(labels[2], {L + 125, T + 18}, cv::Scalar(30, 30, 200));
  text(fmt::format("{:.3g}", std::pow(10, hi)), {5, T + 5}, cv::Scalar(0, 0, 0));
  text(fmt::format("{:.3g}", std::pow(10, lo)), {5, H - B}, cv::Scalar(0, 0, 0));
  if (vhi > vlo && vlo < 1e29) {
    text(fmt::format("{:.1f}", vhi), {W - R + 5, T + 5}, cv::Scalar(30, 30, 200));
    text(fmt::format("{:.1f}", vlo), {W - R + 5, H - B}, cv::Scalar(30, 30, 200));
  }
  text(fmt::format("iteration {:.0f}", x0), {L, H - B + 20}, cv::Scalar(0, 0, 0));
  text(fmt::format("{:.0f}", x1), {W - R - 50, H - B + 20}, cv::Scalar(0, 0, 0));
  write_png_atomic(path, img);
}

}  // namespace bipo_train

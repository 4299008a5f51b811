#include "bipo_train/vq_run.h"

#include <fmt/format.h>

#include <array>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <optional>

#include "bipo/convert.h"
#include "bipo/device.h"
#include "bipo/error.h"
#include "bipo/state_dict.h"
#include "bipo_train/checkpoint.h"
#include "motion/data/dataset.h"
#include "motion/data/loader.h"

namespace fs = std::filesystem;

namespace bipo_train {

namespace {

bool csv_has_column(const std::string& path, const std::string& column) {
  std::ifstream f(path);
  std::string header;
  std::getline(f, header);
  return ("," + header + ",").find("," + column + ",") != std::string::npos;
}

// `cfg` with the parts not in `trained` taken from `kept` (the --init tokenizer's config).
bipo::VQConfig config_with_kept_parts(bipo::VQConfig cfg, const bipo::VQConfig& kept,
                                      const std::vector<std::string>& trained, const std::string& file) {
  auto differ = [&](const char* field, const std::string& a, const std::string& b) {
    throw bipo::Error(fmt::format("--init '{}': {} is {} there and {} in this run: a part cannot be retrained alone "
                                  "unless the rest of the architecture matches",
                                  file, field, a, b));
  };
  if (kept.n_parts() != cfg.n_parts()) differ("the number of parts", std::to_string(kept.n_parts()), std::to_string(cfg.n_parts()));
  if (kept.down_t != cfg.down_t) differ("down_t", std::to_string(kept.down_t), std::to_string(cfg.down_t));
  if (kept.stride_t != cfg.stride_t) differ("stride_t", std::to_string(kept.stride_t), std::to_string(cfg.stride_t));
  if (kept.depth != cfg.depth) differ("depth", std::to_string(kept.depth), std::to_string(cfg.depth));
  if (kept.dilation_growth_rate != cfg.dilation_growth_rate)
    differ("dilation_growth_rate", std::to_string(kept.dilation_growth_rate), std::to_string(cfg.dilation_growth_rate));
  if (kept.mu != cfg.mu) differ("mu", fmt::format("{}", kept.mu), fmt::format("{}", cfg.mu));
  for (int p = 0; p < cfg.n_parts(); ++p) {
    if (kept.parts[p].name != cfg.parts[p].name || kept.parts[p].input_dim != cfg.parts[p].input_dim)
      differ(fmt::format("part {}", p).c_str(), fmt::format("'{}' ({} dims)", kept.parts[p].name, kept.parts[p].input_dim),
             fmt::format("'{}' ({} dims)", cfg.parts[p].name, cfg.parts[p].input_dim));
    if (std::find(trained.begin(), trained.end(), cfg.parts[p].name) == trained.end()) cfg.parts[p] = kept.parts[p];
  }
  cfg.validate();
  return cfg;
}

void check_same_normalization(const motion::Normalizer& a, const motion::Normalizer& b, const std::string& file,
                              const std::string& mean_path, const std::string& std_path) {
  for (const auto* which : {&a.mean, &a.std}) {
    const bool is_mean = which == &a.mean;
    const auto& x = *which;
    const auto& y = is_mean ? b.mean : b.std;
    if (x.numel() != y.numel())
      throw bipo::Error(fmt::format("--init '{}': {} dims of normalization, '{}' has {}", file, x.numel(),
                                    is_mean ? mean_path : std_path, y.numel()));
    for (int64_t i = 0; i < x.numel(); ++i)
      if (x.data[i] != y.data[i])
        throw bipo::Error(fmt::format("--init '{}': its {} differs from the dataset's '{}' at dim {} ({} vs {}): its "
                                      "kept parts would see other inputs",
                                      file, is_mean ? "mean" : "std", is_mean ? mean_path : std_path, i, x.data[i],
                                      y.data[i]));
  }
}

// Every tensor of the parts not in `trained` (encoder, decoder, codebook), from `from` into `to`.
void copy_kept_parts(bipo::Tokenizer& from, bipo::Tokenizer& to, const std::vector<std::string>& trained) {
  torch::NoGradGuard ng;
  auto src = from.net()->named_parameters(true);
  for (const auto& b : from.net()->named_buffers(true)) src.insert(b.key(), b.value());
  auto copy = [&](const std::string& name, torch::Tensor& dst) {
    for (const auto& p : to.config().parts) {
      if (std::find(trained.begin(), trained.end(), p.name) != trained.end()) continue;
      for (const char* kind : {"enc_", "dec_", "quantizer_"})
        if (name.rfind(fmt::format("vqvae.{}{}.", kind, p.name), 0) == 0) {
          dst.copy_(src[name]);
          return;
        }
    }
  };
  for (auto& kv : to.net()->named_parameters(true)) copy(kv.key(), kv.value());
  for (auto& kv : to.net()->named_buffers(true)) copy(kv.key(), kv.value());
  to.update_hash();
}

}  // namespace

VQRunResult run_vq_training(VQRunOptions o) {
  bipo::DistGroup* dist = o.dist.get();
  const bool lead = !dist || dist->rank() == 0;
  if (!lead) o.log = nullptr, o.progress = nullptr;
  auto say = [&](const std::string& m) {
    if (o.log) o.log(m);
  };
  auto& opt = o.train;
  opt.validate();
  const auto dev = bipo::parse_device(o.device);
  const motion::Dataset ds(o.data);
  auto norm = motion::Normalizer::load(ds.mean_path(), ds.std_path());
  const std::string last = o.run_dir + "/last.tok", state = o.run_dir + "/last.state";
  const std::string prev = o.run_dir + "/last.prev.tok";  // bipo_train/checkpoint.h
  if (lead) fs::create_directories(o.run_dir);
  if (o.resume && lead) {
    const bool restored = match_checkpoint_to_state(last, prev, state, [](const std::string& p) {
      try {
        return nlohmann::json::parse(bipo::read_safetensors(p).metadata.at("train")).at("iteration").get<int64_t>();
      } catch (const std::exception& e) {
        throw bipo::Error(fmt::format("--resume: '{}': no training iteration recorded: {}", p, e.what()));
      }
    });
    if (restored) say(fmt::format("the run stopped between its two checkpoint files: resuming from '{}'", prev));
  }
  std::optional<bipo::Tokenizer> init;
  if (!o.resume) {
    if (!opt.parts.empty() && o.init.empty())
      throw bipo::Error(fmt::format("training only the parts {} needs the tokenizer that holds the others (--init)",
                                    fmt::join(opt.parts, ", ")));
    if (opt.parts.empty() && !o.init.empty())
      throw bipo::Error(fmt::format("--init '{}': name the parts to retrain (--parts); the others are kept", o.init));
    if (!o.init.empty()) {
      init.emplace(bipo::Tokenizer::load(o.init, dev));
      o.config = config_with_kept_parts(o.config, init->config(), opt.parts, o.init);
      check_same_normalization(init->normalizer(), norm, o.init, ds.mean_path(), ds.std_path());
      opt.init = o.init, opt.init_hash = init->hash();
    }
  }
  torch::manual_seed(opt.seed);
  bipo::Tokenizer tok = o.resume ? bipo::Tokenizer::load(last, dev) : bipo::Tokenizer(o.config, norm, dev);
  if (o.resume) opt = VQTrainOptions::from_json(tok.train_info().at("options"));
  if (o.resume && !o.init.empty() && bipo::Tokenizer::load(o.init, dev).hash() != opt.init_hash)
    throw bipo::Error(fmt::format("--resume: '{}' is not the tokenizer this run kept its parts from ({}, hash {})",
                                  o.init, opt.init.empty() ? "none" : opt.init, opt.init_hash));
  if (init) copy_kept_parts(*init, tok, opt.parts);
  VQTrainer tr(tok, opt);
  if (o.resume) tr.load_state(state);
  if (dist) {
    nlohmann::json fp = opt.to_json();
    fp["config"] = tok.config().to_json();
    fp["iteration"] = tr.iteration();
    fp["data"] = ds.split_ids("train").size();
    fp["val"] = ds.split_ids(o.val_split).size();
    bipo::check_same_config(*dist, fp.dump(), "vq config");
    tr.set_dist(o.dist);  // rank 0's weights and codebooks everywhere
  }

  motion::LoaderOptions lo;
  lo.source = o.data, lo.batch_size = opt.batch_size, lo.window = opt.window, lo.normalizer = norm, lo.seed = opt.seed;
  motion::Loader loader(lo);
  for (int64_t i = 0; i < tr.iteration(); ++i) loader.next();  // replay the sampled batches
  std::vector<motion::FloatArray> val;
  if (lead)
    for (const auto& id : ds.split_ids(o.val_split))
      if (static_cast<int>(val.size()) < o.val_clips) val.push_back(ds.features(id));

  const auto parts = tok.config().parts;
  std::ofstream csv;
  if (lead) {
    if (o.resume) trim_log(o.run_dir + "/log.csv", tr.iteration());
    csv.open(o.run_dir + "/log.csv", o.resume ? std::ios::app : std::ios::trunc);
    if (!o.resume) {
      csv << "iteration,lr,loss,recon,commit,vel";
      for (const auto& p : parts) csv << ",ppl_" << p.name << ",used_" << p.name;
      csv << ",val_l1,val_mpjpe_mm,val_mpjpe_aligned_mm\n";
    }
  }
  // A run begun before the aligned MPJPE existed keeps its columns when resumed.
  const bool aligned_column = !lead || !o.resume || csv_has_column(o.run_dir + "/log.csv", "val_mpjpe_aligned_mm");
  std::vector<std::array<double, 4>> curve;
  double best = tok.train_info().value("best_mpjpe_mm", 1e30);
  const auto t0 = std::chrono::steady_clock::now();
  const int64_t it0 = tr.iteration(), total = tr.total_iterations();
  auto save = [&](double mpjpe, const ValStats& v) {
    tok.train_info() = {{"options", opt.to_json()}, {"iteration", tr.iteration()},
                        {"val", {{"feature_l1", v.feature_l1}, {"mpjpe_mm", v.mpjpe_mm},
                                 {"mpjpe_aligned_mm", v.mpjpe_aligned_mm}, {"split", o.val_split}}},
                        {"data", o.data}, {"best_mpjpe_mm", std::min(best, mpjpe)},
                        {"world_size", dist ? dist->world_size() : 1}};
    if (mpjpe < best) {
      best = mpjpe;
      tok.save(o.run_dir + "/best.tok");
    }
    keep_previous_checkpoint(last, prev);
    tok.save(last);
    tr.save_state(state);
    write_loss_plot(o.run_dir + "/loss.png", curve);
  };
  std::vector<std::string> names;
  for (const auto& p : parts) names.push_back(p.name);
  while (!tr.done()) {
    const auto b = loader.next();
    const auto s = tr.step(bipo::to_tensor(b.features));
    if (!lead) continue;
    double vl1 = NAN, vmm = NAN, vam = NAN;
    const bool eval = tr.iteration() % o.eval_every == 0 || tr.done();
    ValStats v;
    if (eval) {
      v = tr.validate(val);
      vl1 = v.feature_l1, vmm = v.mpjpe_mm, vam = v.mpjpe_aligned_mm;
    }
    if (tr.iteration() % o.log_every == 0 || eval) {
      csv << fmt::format("{},{:.6g},{:.6g},{:.6g},{:.6g},{:.6g}", s.iteration, s.lr, s.loss, s.recon, s.commit, s.vel);
      for (size_t p = 0; p < parts.size(); ++p) csv << fmt::format(",{:.2f},{}", s.perplexity[p], s.codes_used[p]);
      csv << fmt::format(",{:.6g},{:.6g}", vl1, vmm) << (aligned_column ? fmt::format(",{:.6g}\n", vam) : "\n");
      curve.push_back({static_cast<double>(s.iteration), s.loss, s.recon, vmm});
    }
    if (o.progress) {
      const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      o.progress({&s, total, secs * tr.iteration() / std::max<int64_t>(tr.iteration() - it0, 1), names});
    }
    if (eval) {
      say(fmt::format("val: feature L1 {:.4f}, MPJPE {:.1f} mm (root-aligned {:.1f} mm) ({} clips)", v.feature_l1,
                      v.mpjpe_mm, v.mpjpe_aligned_mm, v.n_clips));
      csv.flush();
      save(v.mpjpe_mm, v);
    }
  }
  if (dist) dist->barrier("the end of training");
  say(fmt::format("done: {} (best val MPJPE {:.1f} mm)", last, best));
  return {tr.iteration(), best, last};
}

ValStats validate_tokenizer_file(const std::string& tokenizer, const std::string& data, const std::string& val_split,
                                 int val_clips, const std::string& device) {
  if (val_clips < 1) throw bipo::Error(fmt::format("validation clips {}: expected at least 1", val_clips));
  bipo::Tokenizer tok = bipo::Tokenizer::load(tokenizer, bipo::parse_device(device));
  const motion::Dataset ds(data);
  std::vector<motion::FloatArray> val;
  for (const auto& id : ds.split_ids(val_split))
    if (static_cast<int>(val.size()) < val_clips) val.push_back(ds.features(id));
  const auto v = validate_tokenizer(tok, val);
  if (v.n_clips == 0)
    throw bipo::Error(fmt::format("'{}': split '{}' has no clip of at least {} frames to validate on", data,
                                  val_split, tok.frames_per_token()));
  return v;
}

}  // namespace bipo_train

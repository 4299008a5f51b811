// motion-train-vq: trains the six part VQ-VAEs (the tokenizer) on a dataset folder.
// Run folder: last.tok / best.tok (tokenizers), last.state (resume state), log.csv, loss.png.
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>

#include "common/app.h"
#include "common/args.h"
#include "common/bipo/model_args.h"
#include "common/progress.h"
#include "bipo/device.h"
#include "bipo/convert.h"
#include "bipo_train/vq_trainer.h"
#include "motion/data/dataset.h"
#include "motion/data/loader.h"

namespace fs = std::filesystem;

int main(int argc, char** argv) {
  return app::run("motion-train-vq", [&] {
    auto cli = app::make_cli("motion-train-vq", "Trains the part VQ-VAE tokenizer (official BiPO recipe by default).",
                             "motion-train-vq data/synthetic -o runs/vq --iters 2000 --eval-every 500");
    bipo_train::VQTrainOptions o;
    app::CommonOptions common;
    common.seed = o.seed;
    std::string data, run_dir, val_split = "val", vq_json;
    int root_width = 64, width = 128, codes = 512, eval_every = 1000, val_clips = 64, log_every = 1, down_t = 2, depth = 3;
    bool resume = false;
    cli->add_option("data", data, "dataset folder (HumanML3D layout, Mean.npy/Std.npy inside)")->required();
    cli->add_option("-o,--output", run_dir, "run folder")->required();
    cli->add_flag("--resume", resume, "continue exactly from <run>/last.tok + last.state");
    cli->add_option("--vq-config", vq_json, "VQ architecture JSON (overrides the width flags)");
    cli->add_option("--root-width", root_width, "Root conv width = code dim");
    cli->add_option("--width", width, "conv width = code dim of the other parts");
    cli->add_option("--codes", codes, "codebook size per part");
    cli->add_option("--down-t", down_t, "down-sampling stages (2: 4 frames per token)");
    cli->add_option("--depth", depth, "ResNet blocks per stage");
    cli->add_option("--batch", o.batch_size, "windows per batch");
    cli->add_option("--window", o.window, "frames per window");
    cli->add_option("--warmup", o.warmup, "warm-up iterations");
    cli->add_option("--iters", o.iterations, "iterations after the warm-up");
    cli->add_option("--lr", o.lr, "peak learning rate");
    cli->add_option("--milestones", o.milestones, "lr decay points (post-warm-up iterations)")->delimiter(',');
    cli->add_option("--gamma", o.gamma, "lr decay factor");
    cli->add_option("--weight-decay", o.weight_decay, "AdamW weight decay");
    cli->add_option("--beta1", o.beta1, "AdamW beta1"), cli->add_option("--beta2", o.beta2, "AdamW beta2");
    cli->add_option("--commit", o.commit, "commitment loss weight"), cli->add_option("--vel", o.vel, "velocity loss weight");
    cli->add_option("--recon", o.recon, "reconstruction loss: l1_smooth, l1, l2");
    app::add_seed(*cli, common)->description("Seed of the weights, the sampling and the codebook noise");
    cli->add_option("--eval-every", eval_every, "validate and save every N iterations");
    cli->add_option("--val-split", val_split, "split used for validation");
    cli->add_option("--val-clips", val_clips, "validation clips (first N of the split)");
    cli->add_option("--log-every", log_every, "CSV row every N iterations");
    app::add_device(*cli, common), app::add_threads(*cli, common), app::add_log_level(*cli);
    app::parse(*cli, argc, argv);
    o.seed = common.seed;
    o.validate();
    app::apply_threads(common);
    const auto dev = bipo::parse_device(common.device);

    const motion::Dataset ds(data);
    auto norm = motion::Normalizer::load(ds.mean_path(), ds.std_path());
    const std::string last = run_dir + "/last.tok", state = run_dir + "/last.state";
    fs::create_directories(run_dir);
    torch::manual_seed(o.seed);
    bipo::VQConfig cfg = bipo::VQConfig::uniform(root_width, width, codes);
    cfg.down_t = down_t, cfg.depth = depth;
    if (!vq_json.empty()) cfg = bipo::VQConfig::from_json(nlohmann::json::parse(std::ifstream(vq_json)));
    bipo::Tokenizer tok = resume ? bipo::Tokenizer::load(last, dev) : bipo::Tokenizer(cfg, norm, dev);
    if (resume) o = bipo_train::VQTrainOptions::from_json(tok.train_info().at("options"));
    bipo_train::VQTrainer tr(tok, o);
    if (resume) tr.load_state(state);

    motion::LoaderOptions lo;
    lo.source = data, lo.batch_size = o.batch_size, lo.window = o.window, lo.normalizer = norm, lo.seed = o.seed;
    motion::Loader loader(lo);
    for (int64_t i = 0; i < tr.iteration(); ++i) loader.next();  // replay the sampled batches
    std::vector<motion::FloatArray> val;
    for (const auto& id : ds.split_ids(val_split))
      if (static_cast<int>(val.size()) < val_clips) val.push_back(ds.features(id));

    const auto parts = tok.config().parts;
    std::ofstream csv(run_dir + "/log.csv", resume ? std::ios::app : std::ios::trunc);
    if (!resume) {
      csv << "iteration,lr,loss,recon,commit,vel";
      for (const auto& p : parts) csv << ",ppl_" << p.name << ",used_" << p.name;
      csv << ",val_l1,val_mpjpe_mm\n";
    }
    std::vector<std::array<double, 4>> curve;
    double best = tok.train_info().value("best_mpjpe_mm", 1e30);
    const bool tty = isatty(STDERR_FILENO) && app::log_level() >= app::LogLevel::kInfo;
    const auto t0 = std::chrono::steady_clock::now();
    const int64_t it0 = tr.iteration(), total = tr.total_iterations();
    auto save = [&](double mpjpe, const bipo_train::ValStats& v) {
      tok.train_info() = {{"options", o.to_json()}, {"iteration", tr.iteration()},
                          {"val", {{"feature_l1", v.feature_l1}, {"mpjpe_mm", v.mpjpe_mm}, {"split", val_split}}},
                          {"data", data}, {"best_mpjpe_mm", std::min(best, mpjpe)}};
      if (mpjpe < best) {
        best = mpjpe;
        tok.save(run_dir + "/best.tok");
      }
      tok.save(last);
      tr.save_state(state);
      bipo_train::write_loss_plot(run_dir + "/loss.png", curve);
    };
    while (!tr.done()) {
      const auto b = loader.next();
      const auto s = tr.step(bipo::to_tensor(b.features));
      double vl1 = NAN, vmm = NAN;
      const bool eval = tr.iteration() % eval_every == 0 || tr.done();
      bipo_train::ValStats v;
      if (eval) {
        v = tr.validate(val);
        vl1 = v.feature_l1, vmm = v.mpjpe_mm;
      }
      if (tr.iteration() % log_every == 0 || eval) {
        csv << fmt::format("{},{:.6g},{:.6g},{:.6g},{:.6g},{:.6g}", s.iteration, s.lr, s.loss, s.recon, s.commit, s.vel);
        for (size_t p = 0; p < parts.size(); ++p) csv << fmt::format(",{:.2f},{}", s.perplexity[p], s.codes_used[p]);
        csv << fmt::format(",{:.6g},{:.6g}\n", vl1, vmm);
        curve.push_back({static_cast<double>(s.iteration), s.loss, s.recon, vmm});
      }
      // The shared progress line (common/progress.h), with the rate of this process's iterations.
      const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      std::string ppl;
      for (size_t p = 0; p < parts.size(); ++p)
        ppl += fmt::format(" {}:{:.0f}/{}", parts[p].name, s.perplexity[p], s.codes_used[p]);
      const auto line = fmt::format(
          "{}  loss {:.4f} rec {:.4f} com {:.4f} vel {:.4f} ppl/used{}",
          app::Progress::format_line("training", tr.iteration(), total,
                                     secs * tr.iteration() / std::max<int64_t>(tr.iteration() - it0, 1), "it", 20),
          s.loss, s.recon, s.commit, s.vel, ppl);
      if (tty) fmt::print(stderr, "\r{} ", line);
      else if (tr.iteration() % log_every == 0 || eval) app::info("{}", line);
      if (eval) {
        if (tty) fmt::print(stderr, "\n");
        app::info("val: feature L1 {:.4f}, MPJPE {:.1f} mm ({} clips)", v.feature_l1, v.mpjpe_mm, v.n_clips);
        csv.flush();
        save(v.mpjpe_mm, v);
      }
    }
    if (tty) fmt::print(stderr, "\n");
    app::info("done: {} (best val MPJPE {:.1f} mm)", last, best);
    return 0;
  });
}

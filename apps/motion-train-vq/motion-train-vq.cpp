// motion-train-vq: trains the six part VQ-VAEs (the tokenizer) on a dataset folder. An adapter
// over bipo_train::run_vq_training (bipo_train/vq_run.h), which documents the run folder.
#include <fstream>

#include "bipo_train/blas_threads.h"
#include "bipo_train/vq_run.h"
#include "common/app.h"
#include "common/args.h"
#include "common/bipo/model_args.h"
#include "common/progress.h"

int main(int argc, char** argv) {
  return app::run("motion-train-vq", [&] {
    auto cli = app::make_cli("motion-train-vq", "Trains the part VQ-VAE tokenizer (official BiPO recipe by default).",
                             "motion-train-vq data/synthetic -o runs/vq --iters 2000 --eval-every 500");
    bipo_train::VQRunOptions r;
    auto& o = r.train;
    app::CommonOptions common;
    common.seed = o.seed;
    app::DistOptions d;
    std::string vq_json;
    int root_width = 64, width = 128, codes = 512, down_t = 2, depth = 3;
    cli->add_option("data", r.data, "dataset folder (HumanML3D layout, Mean.npy/Std.npy inside)")->required();
    std::string validate;
    auto* out = cli->add_option("-o,--output", r.run_dir, "run folder (required unless --validate)");
    cli->add_option("--validate", validate, "train nothing: print the validation of this tokenizer file on --val-split/"
                    "--val-clips as one JSON line (feature L1, MPJPE, MoMask's root-aligned MPJPE)")->excludes(out);
    cli->add_flag("--resume", r.resume, "continue exactly from <run>/last.tok + last.state");
    cli->add_option("--parts", o.parts, "train only these parts (e.g. Root), keeping the others of --init as they "
                    "are: the retrained tokenizer gives their old codes")->delimiter(',');
    cli->add_option("--init", r.init, "with --parts: the tokenizer whose other parts (weights, codebooks, widths) are kept");
    cli->add_option("--vq-config", vq_json, "VQ architecture JSON (overrides the width flags)");
    cli->add_option("--root-width", root_width, "Root conv width = code dim");
    cli->add_option("--width", width, "conv width = code dim of the other parts");
    cli->add_option("--codes", codes, "codebook size per part");
    cli->add_option("--down-t", down_t, "down-sampling stages (2: 4 frames per token)");
    cli->add_option("--depth", depth, "ResNet blocks per stage");
    cli->add_option("--batch", o.batch_size, "windows per global batch (with N ranks, a multiple of N: each trains on "
                    "its 1/N, the same training as one process)");
    cli->add_option("--window", o.window, "frames per window");
    cli->add_option("--warmup", o.warmup, "warm-up iterations");
    cli->add_option("--iters", o.iterations, "iterations after the warm-up");
    cli->add_option("--lr", o.lr, "peak learning rate");
    cli->add_option("--milestones", o.milestones, "lr decay points (post-warm-up iterations)")->delimiter(',');
    cli->add_option("--gamma", o.gamma, "lr decay factor");
    cli->add_option("--weight-decay", o.weight_decay, "AdamW weight decay");
    cli->add_option("--beta1", o.beta1, "AdamW beta1"), cli->add_option("--beta2", o.beta2, "AdamW beta2");
    cli->add_option("--commit", o.commit, "commitment loss weight"), cli->add_option("--vel", o.vel, "velocity loss weight");
    cli->add_option("--traj", o.traj, "root trajectory loss weight (0, the official recipe): L1 in metres between the "
                    "root paths integrated from the reconstructed and the input root velocities over each window");
    cli->add_option("--recon", o.recon, "reconstruction loss: l1_smooth, l1, l2");
    app::add_seed(*cli, common)->description("Seed of the weights, the sampling and the codebook noise");
    cli->add_option("--eval-every", r.eval_every, "validate and save every N iterations");
    cli->add_option("--val-split", r.val_split, "split used for validation");
    cli->add_option("--val-clips", r.val_clips, "validation clips (first N of the split)");
    cli->add_option("--log-every", r.log_every, "CSV row every N iterations");
    app::add_device(*cli, common), app::add_threads(*cli, common), app::add_log_level(*cli);
    app::add_dist_options(*cli, d);
    app::parse(*cli, argc, argv);
    if (validate.empty() && r.run_dir.empty()) throw CLI::RequiredError("--output");
    o.seed = common.seed;
    app::apply_threads(common);
    bipo_train::pin_blas_threads(torch::get_num_threads());  // docs/apps.md "Determinism"
    r.device = common.device;
    if (!validate.empty()) {
      const auto v = bipo_train::validate_tokenizer_file(validate, r.data, r.val_split, r.val_clips, r.device);
      fmt::print("{}\n", nlohmann::json{{"tokenizer", validate}, {"split", r.val_split}, {"clips", v.n_clips},
                                        {"poses", v.n_poses}, {"feature_l1", v.feature_l1}, {"mpjpe_mm", v.mpjpe_mm},
                                        {"mpjpe_aligned_mm", v.mpjpe_aligned_mm}}.dump());
      return 0;
    }
    r.config = bipo::VQConfig::uniform(root_width, width, codes);
    r.config.down_t = down_t, r.config.depth = depth;
    if (!vq_json.empty()) r.config = bipo::VQConfig::from_json(nlohmann::json::parse(std::ifstream(vq_json)));

    app::StatusLine status;
    r.log = [&](const std::string& m) { status.message(m); };
    r.progress = [&](const bipo_train::VQRunProgress& p) {
      const auto& s = *p.step;
      std::string ppl;
      for (size_t k = 0; k < p.part_names.size(); ++k)
        if (s.codes_used[k] >= 0) ppl += fmt::format(" {}:{:.0f}/{}", p.part_names[k], s.perplexity[k], s.codes_used[k]);
      status.draw(fmt::format("{}  loss {:.4f} rec {:.4f} com {:.4f} vel {:.4f}{} ppl/used{}",
                              app::Progress::format_line("training", s.iteration, p.total, p.elapsed_s, "it", 20),
                              s.loss, s.recon, s.commit, s.vel, s.traj > 0 ? fmt::format(" traj {:.4f} m", s.traj) : "", ppl),
                  s.iteration % r.log_every == 0);
    };
    r.dist = app::join_dist(d);
    bipo_train::run_vq_training(r);
    return 0;
  });
}

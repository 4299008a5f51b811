// motion-train-eval: trains a T2M-style evaluator (movement auto-encoder, then contrastive
// text-motion matching) on a dataset in the HumanML3D layout, for datasets with no official one.
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <cstdio>
#include <filesystem>

#include "bipo/error.h"
#include "bipo/evaluator.h"
#include "bipo_train/blas_threads.h"
#include "bipo_train/evaluator_training.h"
#include "common/app.h"
#include "common/bipo/model_args.h"
#include "motion/io/npy.h"

namespace {

int train_main(int argc, char** argv) {
  CLI::App cli{"Trains a text-motion matching evaluator as T2M did (movement auto-encoder, then "
               "contrastive matching). Word vectors: --glove, or learned from the training "
               "captions (stored in the output). Progress goes to stderr.",
               "motion-train-eval"};
  bipo_train::EvaluatorTrainOptions opt;
  std::string output, mean_path, std_path, size = "official";
  cli.add_option("--data", opt.data, "Dataset folder (HumanML3D layout)")->required();
  cli.add_option("-o,--output", output, "Evaluator weights to write (.safetensors)")->required();
  cli.add_option("--split", opt.split, "Training split")->capture_default_str();
  cli.add_option("--glove", opt.glove_dir, "GloVe folder (see docs/evaluator.md); default: learn vectors");
  cli.add_option("--glove-prefix", opt.glove_prefix, "File prefix of the word vectors")->capture_default_str();
  cli.add_option("--mean", mean_path, "Normalization mean (default: <data>/Mean.npy)");
  cli.add_option("--std", std_path, "Normalization std (default: <data>/Std.npy)");
  cli.add_option("--size", size, "official (512/1024 hidden) or small (128/256)")
      ->check(CLI::IsMember({"official", "small"}))->capture_default_str();
  cli.add_option("--word-dim", opt.sizes.dim_word, "Dimension of learned word vectors")->capture_default_str();
  cli.add_option("--decomp-iters", opt.decomp_iters, "Auto-encoder iterations")->capture_default_str();
  cli.add_option("--decomp-batch", opt.decomp_batch, "Auto-encoder batch")->capture_default_str();
  cli.add_option("--window", opt.window, "Auto-encoder window in frames")->capture_default_str();
  cli.add_option("--match-iters", opt.match_iters, "Matching iterations")->capture_default_str();
  cli.add_option("--batch-size", opt.set.batch_size, "Matching batch")->capture_default_str();
  cli.add_option("--lr", opt.lr, "Matching learning rate")->capture_default_str();
  cli.add_option("--decomp-lr", opt.decomp_lr, "Auto-encoder learning rate")->capture_default_str();
  cli.add_option("--margin", opt.margin, "Contrastive margin")->capture_default_str();
  cli.add_option("--seed", opt.seed, "Seed")->capture_default_str();
  cli.add_option("--log-every", opt.log_every, "Iterations between progress lines")->capture_default_str();
  cli.add_option("--dropout", opt.dropout, "Movement encoder dropout (T2M: 0.2)")->capture_default_str();
  app::DistOptions d;
  app::add_dist_options(cli, d);
  cli.footer("Data-parallel under torchrun, srun or scripts/dist_local.sh (docs/distributed.md): "
             "--decomp-batch and --batch-size stay the global batches, each rank computes a slice "
             "of the rows and the matching stage all-gathers the embeddings. Only dropout draws "
             "differ from one process (--dropout 0 makes N ranks train exactly as one).");
  try {
    cli.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return cli.exit(e);
  }
  if (size == "small") {
    opt.sizes.dim_text_hidden = opt.sizes.dim_coemb_hidden = 128;
    opt.sizes.dim_movement_enc_hidden = opt.sizes.dim_movement_latent = 128;
    opt.sizes.dim_motion_hidden = 256;
  }
  bipo_train::pin_blas_threads(torch::get_num_threads());  // docs/apps.md "Determinism"
  const auto dist = app::join_dist(d);
  const bool lead = !dist || dist->rank() == 0;  // rank 0 reports and writes
  if (lead) opt.progress = [](const std::string& line) { fmt::print(stderr, "{}\n", line); };
  opt.validate();
  if (mean_path.empty()) mean_path = (std::filesystem::path(opt.data) / "Mean.npy").string();
  if (std_path.empty()) std_path = (std::filesystem::path(opt.data) / "Std.npy").string();
  const auto norm = motion::Normalizer::load(mean_path, std_path);
  auto res = bipo_train::train_evaluator(opt, norm, dist.get());
  if (!lead) {
    dist->barrier("waiting for rank 0 to write the evaluator");
    return 0;
  }
  bipo::save_evaluator(output, res.evaluator, res.word_vectors, res.vocab);
  if (dist) dist->barrier("waiting for rank 0 to write the evaluator");
  fmt::print(stderr, "motion-train-eval: wrote '{}' (auto-encoder L1 {:.5f}, matching loss {:.4f})\n",
             output, res.last_rec_loss, res.last_match_loss);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  return app::run("motion-train-eval", [&] { return train_main(argc, argv); });
}

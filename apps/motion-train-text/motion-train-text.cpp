// motion-train-text: trains the built-in text encoder on a HumanML3D-layout dataset's captions
// (contrastively against its motions) and writes the weights.
//
//   motion-train-text --data data/synthetic -o models/builtin_text.safetensors --seed 0
#include <fmt/format.h>

#include <CLI/CLI.hpp>

#include "bipo_train/blas_threads.h"
#include "bipo_train/text_train.h"
#include "common/app.h"
#include "common/bipo/model_args.h"

int main(int argc, char** argv) {
  return app::run("motion-train-text", [&]() -> int {
    CLI::App cli{
        "Trains the built-in text encoder (word BiGRU, InfoNCE against a motion encoder)."};
    std::string data, out, split = "train", eval_split = "test";
    bipo::TextTrainOptions o;
    int threads = 2;
    bool quiet = false;
    cli.add_option("--data", data,
                   "Dataset folder (new_joint_vecs/, texts/, Mean.npy, Std.npy, splits)")
        ->required();
    cli.add_option("-o,--output", out, "Output weights (.safetensors)")->required();
    cli.add_option("--split", split, "Training split");
    cli.add_option("--eval-split", eval_split,
                   "Held-out split for the retrieval report ('' to skip)");
    cli.add_option("--epochs", o.epochs, "Epochs")->check(CLI::PositiveNumber);
    cli.add_option("--batch-size", o.batch_size, "Batch size (>= 2)")
        ->check(CLI::Range(2, 1 << 16));
    cli.add_option("--lr", o.lr, "Adam learning rate")->check(CLI::PositiveNumber);
    cli.add_option("--temperature", o.temperature, "InfoNCE temperature")
        ->check(CLI::PositiveNumber);
    cli.add_option("--min-count", o.min_count, "Vocabulary: minimum word count")
        ->check(CLI::PositiveNumber);
    cli.add_option("--word-dropout", o.word_dropout, "Probability of training a word as <unk>")
        ->check(CLI::Range(0.0, 0.9));
    cli.add_option("--max-frames", o.max_frames, "Random crop length of long motions")
        ->check(CLI::PositiveNumber);
    cli.add_option("--hidden", o.hidden, "Text GRU width per direction")
        ->check(CLI::PositiveNumber);
    cli.add_option("--embed", o.embed_dim, "Word embedding width")->check(CLI::PositiveNumber);
    cli.add_option("--motion-hidden", o.motion_hidden, "Motion GRU width per direction")
        ->check(CLI::PositiveNumber);
    cli.add_option("--seed", o.seed, "Random seed (same seed, data and threads: same weights)");
    cli.add_option("--threads", threads, "CPU threads")->check(CLI::Range(1, 256));
    cli.add_flag("-q,--quiet", quiet, "No progress on stderr");
    app::DistOptions d;
    app::add_dist_options(cli, d);
    cli.footer("Data-parallel under torchrun, srun or scripts/dist_local.sh (docs/distributed.md): "
               "--batch-size stays the global batch, each rank encodes a slice of it and the "
               "embeddings are all-gathered, so N ranks train as one process.");
    CLI11_PARSE(cli, argc, argv);
    torch::set_num_threads(threads);
    bipo_train::pin_blas_threads(threads);  // docs/apps.md "Determinism"
    const auto dist = app::join_dist(d);
    const bool lead = !dist || dist->rank() == 0;  // rank 0 reports and writes
    quiet = quiet || !lead;
    const auto pairs = bipo::load_text_motion_pairs(data, split);
    if (!quiet)
      fmt::print(stderr, "motion-train-text: {} (motion, caption) pairs from '{}' split {}\n",
                 pairs.size(), data, split);
    auto result = bipo::train_builtin_text(pairs, o, [&](int epoch, double loss) {
      if (!quiet) fmt::print(stderr, "epoch {}/{}: loss {:.4f}\n", epoch + 1, o.epochs, loss);
    }, dist.get());
    if (!lead) {
      dist->barrier("waiting for rank 0 to write the weights");
      return 0;
    }
    std::map<std::string, std::string> meta = {{"trained_on", data},
                                               {"split", split},
                                               {"seed", std::to_string(o.seed)},
                                               {"epochs", std::to_string(o.epochs)}};
    if (!eval_split.empty()) {
      const auto held = bipo::load_text_motion_pairs(data, eval_split);
      const auto s = bipo::text_retrieval(result.text, result.vocab, result.motion, held);
      fmt::print("{} retrieval: n {} top1 {:.4f} top3 {:.4f} chance {:.4f}\n", eval_split, s.n,
                 s.top1, s.top3, s.chance_top1);
      meta["eval_top1"] = fmt::format("{:.4f}", s.top1);
      meta["eval_top3"] = fmt::format("{:.4f}", s.top3);
    }
    bipo::save_text_train_result(out, result, meta);
    if (dist) dist->barrier("waiting for rank 0 to write the weights");
    return 0;
  });
}

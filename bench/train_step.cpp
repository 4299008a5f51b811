// One training step of the BiPO transformer through the trainer's own code path
// (bipo::TransformerTrainer::step: pkeep corruption, the AR and the bidirectional pass with
// Partial Occlusion, the hybrid loss, backward, AdamW), with random weights and random tokens.
//
//   bench_train_step [--config paper|small|default] [--batch B] [--micro-batch M] [--steps N]
//                    [--warmup W] [--warmup-batch WB] [--threads T] [--seed S]
//
// Prints the seconds per step (median and min of N steps after W warm-up steps) and the process's
// peak RSS. The warm-up steps take batches of WB rows (default B): a warm-up of one micro-batch
// touches the activation memory and the optimizer state at a quarter of the cost at 64/16. --micro-batch M runs each batch as chunks of M rows with gradient accumulation (the
// paper's batch of 64 needs ~33 GB in one piece). The shipped configuration until 2026-12-18 is "default"
// (6 x 64, 2 layers, 4 heads; the shipped model is now 6 x 128); "paper" is 6 x 256, 14 layers, 16 heads.
#include <sys/resource.h>
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "bipo/generate.h"
#include "bipo/transformer.h"
#include "bipo_train/transformer_training.h"

using namespace bipo;

namespace {

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

double peak_rss_mb() {
  struct rusage ru {};
  getrusage(RUSAGE_SELF, &ru);
  return static_cast<double>(ru.ru_maxrss) / 1024.0;  // kB on Linux
}

}  // namespace

int main(int argc, char** argv) {
  std::string config = "paper";
  int64_t batch = 64, micro = 0, warmup_batch = 0;
  int steps = 3, warmup = 1, threads = 0;
  uint64_t seed = 1;
  for (int i = 1; i < argc; ++i) {
    auto next = [&]() -> const char* {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "bench_train_step: %s needs a value\n", argv[i]);
        std::exit(2);
      }
      return argv[++i];
    };
    if (!std::strcmp(argv[i], "--config")) config = next();
    else if (!std::strcmp(argv[i], "--batch")) batch = std::atol(next());
    else if (!std::strcmp(argv[i], "--micro-batch")) micro = std::atol(next());
    else if (!std::strcmp(argv[i], "--steps")) steps = std::atoi(next());
    else if (!std::strcmp(argv[i], "--warmup")) warmup = std::atoi(next());
    else if (!std::strcmp(argv[i], "--warmup-batch")) warmup_batch = std::atol(next());
    else if (!std::strcmp(argv[i], "--threads")) threads = std::atoi(next());
    else if (!std::strcmp(argv[i], "--seed")) seed = std::strtoull(next(), nullptr, 10);
    else {
      std::fprintf(stderr, "bench_train_step: unknown argument '%s'\n", argv[i]);
      return 2;
    }
  }
  if (batch < 1 || micro < 0 || steps < 1 || warmup < 0) {
    std::fprintf(stderr, "bench_train_step: --batch and --steps must be >= 1, --micro-batch and --warmup >= 0\n");
    return 2;
  }
  if (threads > 0) torch::set_num_threads(threads);
  keep_freed_memory();  // as our tools do
  TransformerConfig cfg = TransformerConfig::paper();
  if (config == "small") {
    cfg.embed_dim = 64;
    cfg.num_layers = 4;
    cfg.n_head = 4;
  } else if (config == "default") {  // 6 x 64: the shipped models/bipo.safetensors until 2026-12-18 (now 6 x 128)
    cfg.embed_dim = 64;
    cfg.num_layers = 2;
    cfg.n_head = 4;
  } else if (config != "paper") {
    std::fprintf(stderr, "bench_train_step: --config must be paper, small or default\n");
    return 2;
  }
  torch::manual_seed(static_cast<int64_t>(seed));
  BipoTransformer model(cfg);
  int64_t n_params = 0;
  for (const auto& p : model->parameters()) n_params += p.numel();
  TransformerTrainOptions opts;  // the official recipe: +BA +PO, pkeep 0.4, AdamW (0.5, 0.9), lr 1e-4
  opts.micro_batch = micro;
  opts.seed = seed;
  TransformerTrainer trainer(model, opts);

  // Random data in the dataset layout: per part the codes, END, then PAD to the block; lengths
  // 20..49 tokens; random conditions in place of the text features.
  const int64_t S = cfg.block_size, T = cfg.max_tokens();
  auto gen = at::detail::createCPUGenerator(seed + 1);
  if (warmup_batch <= 0) warmup_batch = batch;
  auto make_batch = [&](int64_t batch) {
    auto targets = torch::full({batch, kNumParts, S}, kPadId, torch::kLong);
    auto lens = torch::randint(20, std::min<int64_t>(50, T + 1), {batch}, gen, torch::kLong);
    auto codes = torch::randint(0, kEndId, {batch, kNumParts, S}, gen, torch::kLong);
    for (int64_t b = 0; b < batch; ++b) {
      const int64_t L = lens[b].item<int64_t>();
      targets[b].narrow(1, 0, L).copy_(codes[b].narrow(1, 0, L));
      targets[b].select(1, L).fill_(kEndId);
    }
    return TransformerBatch{targets, torch::randn({batch, cfg.clip_dim}, gen)};
  };

  const char* blas = std::getenv("OPENBLAS_NUM_THREADS");
  std::printf("config %s (6 x %ld, %ld layers, %ld heads, %.1f M parameters), batch %ld, micro-batch %ld, "
              "warm-up %d x batch %ld, torch threads %d, OPENBLAS_NUM_THREADS %s\n",
              config.c_str(), (long)cfg.embed_dim, (long)cfg.num_layers, (long)cfg.n_head, n_params / 1e6,
              (long)batch, (long)(micro > 0 ? std::min(micro, batch) : batch), warmup, (long)warmup_batch,
              torch::get_num_threads(), blas ? blas : "(unset)");
  std::fflush(stdout);
  std::vector<double> times;
  double loss = 0;
  for (int i = 0; i < warmup + steps; ++i) {
    const auto b = make_batch(i < warmup ? warmup_batch : batch);
    const double t0 = now_s();
    loss = trainer.step(b).loss;
    const double dt = now_s() - t0;
    std::fprintf(stderr, "bench_train_step: step %d%s %.3f s, loss %.4f\n", i + 1, i < warmup ? " (warm-up)" : "", dt,
                 loss);
    if (i >= warmup) times.push_back(dt);
  }
  std::sort(times.begin(), times.end());
  const double median = times.size() % 2 ? times[times.size() / 2]
                                         : 0.5 * (times[times.size() / 2 - 1] + times[times.size() / 2]);
  std::printf("  train step: median %.3f s/step (min %.3f, max %.3f, %zu steps after %d warm-up), %.2f it/s, "
              "last loss %.4f\n",
              median, times.front(), times.back(), times.size(), warmup, 1.0 / median, loss);
  std::printf("  peak RSS: %.0f MB\n", peak_rss_mb());
  return 0;
}

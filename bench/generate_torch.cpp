// Generation and editing timings of the BiPO transformer with random weights.
//
//   bench_generate_torch [--config paper|small|default] [--batch B] [--threads N] [--passes K]
//                        [--steps S] [--repeat R] [--default-malloc] [--gemm] [--refine-passes K]
//                        [--no-recompute] [--part-threads N] [--torch-modules] [--floors]
//                        [--only-floors]
//
// Reports ms per batch and per motion for: the AR phase with the KV cache, the AR phase
// recomputing the prefix (the official code path), the refinement, a full generation with and
// without refinement, and an inpainting edit (middle 50% of 49 tokens, all parts) and an arm edit.
// --passes / --steps time only the first K refinement passes / S AR steps and scale them to the
// full 25 / 51 (labelled "est"), to keep runs short on a shared 2-core machine. --refine-passes K
// (default 5) also times the fast, not bit-exact refinement of K whole-sequence passes.
// --part-threads N sets the pool that runs the six parts of an inference forward
// (bipo/threads.h; default from BIPO_THREADS / OPENBLAS_NUM_THREADS / the CPUs).
// --torch-modules times the AR steps and refinement passes through the torch modules instead
// of the raw-buffer path (transformer_step.cpp), for an A/B in one run. BIPO_DENSE=blas in the
// environment makes the raw path's Linear layers call OpenBLAS instead of the AVX2 kernel of
// bipo/dense.h (the header line says which ran), for the same kind of A/B. --floors first
// measures this machine's read bandwidth and GEMM rate on the part threads and prints the
// floors of the AR phase (memory-bound) and of the refinement (compute-bound) from them; its
// 512 MiB read buffer counts in the peak RSS, so --only-floors prints them and exits.
#include <torch/torch.h>

#include <sys/resource.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include "bipo/dense.h"
#include "bipo/edit.h"
#include "bipo/generate.h"
#include "bipo/threads.h"
#include "bipo/transformer.h"

using namespace bipo;

namespace {

double now_ms() {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

template <typename F>
double best_of(int repeat, F&& f) {
  double best = 1e300;
  for (int r = 0; r < repeat; ++r) {
    const double t0 = now_ms();
    f();
    best = std::min(best, now_ms() - t0);
  }
  return best;
}

// The floors of this machine that the timings are read against (docs/performance.md):
// the read bandwidth of `threads` threads streaming a 512 MiB buffer, and the GEMM rate of
// OpenBLAS on `threads` threads (1024^3 sgemm through torch::mm), both best of 3.
void print_floors(const BipoTransformer& model, int threads) {
  const auto& c = model->config();
  const size_t n = size_t{128} << 20;  // floats: 512 MiB
  std::vector<float> buf(n, 1.0f);
  std::vector<double> sums(static_cast<size_t>(threads));
  const double read_ms = best_of(3, [&] {
    std::vector<std::thread> ts;
    for (int t = 0; t < threads; ++t)
      ts.emplace_back([&, t] {
        const size_t b = n / threads * t, e = t + 1 == threads ? n : n / threads * (t + 1);
        float a0 = 0, a1 = 0, a2 = 0, a3 = 0, a4 = 0, a5 = 0, a6 = 0, a7 = 0;
        for (size_t i = b; i + 8 <= e; i += 8) {
          a0 += buf[i], a1 += buf[i + 1], a2 += buf[i + 2], a3 += buf[i + 3];
          a4 += buf[i + 4], a5 += buf[i + 5], a6 += buf[i + 6], a7 += buf[i + 7];
        }
        sums[static_cast<size_t>(t)] = double(a0 + a1 + a2 + a3 + a4 + a5 + a6 + a7);
      });
    for (auto& t : ts) t.join();
  });
  const double gbs = double(n) * sizeof(float) / (read_ms * 1e6);
  const int before = blas_threads();
  set_blas_threads(threads);
  const auto a = torch::randn({1024, 1024}), b = torch::randn({1024, 1024});
  torch::mm(a, b);
  const double mm_ms = best_of(3, [&] { torch::mm(a, b); });
  set_blas_threads(before);
  const double gflops = 2.0 * 1024 * 1024 * 1024 / (mm_ms * 1e6);
  // The work: the Linear weights that a step uses (all but the condition embedding, applied
  // once); an AR step reads all of them once, a refinement pass multiplies T2 = block + 1 rows
  // by them and adds the attention's 2 x T2^2 x C multiply-adds per part and layer.
  double linear = 0;
  for (const auto& m : model->named_modules())
    if (const auto* l = m.value()->as<torch::nn::Linear>())
      if (m.key().find("cond_emb") == std::string::npos) linear += double(l->weight.numel());
  const double C = double(c.embed_dim), L = double(c.num_layers), T2 = double(c.block_size + 1);
  const double pass_gflop = (2 * T2 * linear + kNumParts * L * 4 * T2 * T2 * C) / 1e9;
  const double ar_gb = double(c.block_size) * linear * sizeof(float) / 1e9;
  std::printf("  floors: %d-thread read %.1f GB/s, %d-thread GEMM %.1f GFLOP/s (checksum %.0f)\n", threads, gbs,
              threads, gflops, sums[0]);
  std::printf("  floor AR phase (%ld steps x %.0f MB of weights) %.0f ms; refinement (%ld passes x %.1f GFLOP) %.0f ms\n",
              (long)c.block_size, linear * sizeof(float) / 1e6, ar_gb / gbs * 1e3, (long)c.max_tokens() / 2,
              pass_gflop, double(c.max_tokens() / 2) * pass_gflop / gflops * 1e3);
  std::fflush(stdout);
}

long minor_faults() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_minflt;
}

}  // namespace

int main(int argc, char** argv) {
  std::string config = "small";
  int64_t batch = 1, passes = 25, steps = 51, fast_passes = 5;
  int threads = 0, repeat = 1, part_pool = 0;
  bool keep_memory = true, gemm = false, recompute = true, raw = true, floors = false, only_floors = false;
  for (int i = 1; i < argc; ++i) {
    auto next = [&]() -> const char* {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "bench_generate_torch: %s needs a value\n", argv[i]);
        std::exit(2);
      }
      return argv[++i];
    };
    if (!std::strcmp(argv[i], "--config")) config = next();
    else if (!std::strcmp(argv[i], "--batch")) batch = std::atol(next());
    else if (!std::strcmp(argv[i], "--threads")) threads = std::atoi(next());
    else if (!std::strcmp(argv[i], "--passes")) passes = std::atol(next());
    else if (!std::strcmp(argv[i], "--steps")) steps = std::atol(next());
    else if (!std::strcmp(argv[i], "--repeat")) repeat = std::atoi(next());
    else if (!std::strcmp(argv[i], "--default-malloc")) keep_memory = false;
    else if (!std::strcmp(argv[i], "--gemm")) gemm = true;
    else if (!std::strcmp(argv[i], "--refine-passes")) fast_passes = std::atol(next());
    else if (!std::strcmp(argv[i], "--no-recompute")) recompute = false;  // skip the official AR path
    else if (!std::strcmp(argv[i], "--part-threads")) part_pool = std::atoi(next());
    else if (!std::strcmp(argv[i], "--torch-modules")) raw = false;
    else if (!std::strcmp(argv[i], "--floors")) floors = true;
    else if (!std::strcmp(argv[i], "--only-floors")) floors = only_floors = true;
    else {
      std::fprintf(stderr, "bench_generate_torch: unknown argument '%s'\n", argv[i]);
      return 2;
    }
  }
  if (threads > 0) torch::set_num_threads(threads);
  if (part_pool > 0) set_part_threads(part_pool);
  if (keep_memory) keep_freed_memory();
  TransformerConfig cfg;  // paper: 6 x 256, 14 layers, 16 heads
  if (config == "small") {
    cfg.embed_dim = 64;
    cfg.num_layers = 4;
    cfg.n_head = 4;
  } else if (config == "default") {  // 6 x 64: the shipped models/bipo.safetensors until 2026-12-18 (now 6 x 128)
    cfg.embed_dim = 64;
    cfg.num_layers = 2;
    cfg.n_head = 4;
  } else if (config != "paper") {
    std::fprintf(stderr, "bench_generate_torch: --config must be paper, small or default\n");
    return 2;
  }
  torch::manual_seed(1);
  BipoTransformer model(cfg);
  model->eval();
  model->raw_inference = raw;
  torch::NoGradGuard ng;
  const auto clip = torch::randn({batch, cfg.clip_dim});
  const char* blas = std::getenv("OPENBLAS_NUM_THREADS");
  std::printf("config %s (6 x %ld, %ld layers, %ld heads), batch %ld, torch threads %d, OPENBLAS_NUM_THREADS %s "
              "(OpenBLAS reports %d), part threads %d, %s (dense: %s), malloc %s\n",
              config.c_str(), (long)cfg.embed_dim, (long)cfg.num_layers, (long)cfg.n_head, (long)batch,
              torch::get_num_threads(), blas ? blas : "(unset)", blas_threads(), part_threads(),
              raw ? "raw inference path" : "torch modules", bipo::dense_backend(), keep_memory ? "keep freed memory" : "default");
  const int64_t T = cfg.max_tokens();
  if (floors) print_floors(model, part_threads());
  if (only_floors) return 0;
  if (gemm) {
    // Six per-part Linear layers vs one stacked baddbmm over [6, N, in] x [6, in, out], at the
    // row counts of the AR step (B), a refinement pass (52 B) and the shapes of the block MLP and
    // the fuse MLP's first layer.
    const int64_t C = cfg.embed_dim;
    const std::pair<int64_t, int64_t> shapes[] = {{C, C}, {C, 4 * C}, {5 * C, (6 * C) / 2}};
    for (int64_t rows : {batch, 52 * batch}) {
      for (auto [in, outf] : shapes) {
        std::vector<torch::Tensor> w, b, x;
        for (int p = 0; p < kNumParts; ++p) {
          w.push_back(torch::randn({outf, in}));
          b.push_back(torch::randn({outf}));
          x.push_back(torch::randn({rows, in}));
        }
        auto wt = torch::stack(w).transpose(1, 2).contiguous();  // [6, in, out]
        auto bs = torch::stack(b).unsqueeze(1);                  // [6, 1, out]
        auto xs = torch::stack(x);                               // [6, rows, in]
        const int reps = rows * in * outf < 4000000 ? 200 : 20;
        const double sep = best_of(3, [&] {
          for (int r = 0; r < reps; ++r)
            for (int p = 0; p < kNumParts; ++p) torch::nn::functional::linear(x[p], w[p], b[p]);
        }) / reps;
        const double stk = best_of(3, [&] {
          for (int r = 0; r < reps; ++r) torch::baddbmm(bs, xs, wt);
        }) / reps;
        std::printf("  gemm rows %5ld  %4ld -> %4ld: 6 x linear %8.3f ms, stacked baddbmm %8.3f ms (%.2fx)\n",
                    (long)rows, (long)in, (long)outf, sep, stk, sep / stk);
      }
    }
    return 0;
  }
  auto report = [&](const char* what, double ms, double scale) {
    const bool est = scale != 1.0;
    std::printf("  %-34s %10.1f ms/batch %10.1f ms/motion%s\n", what, ms * scale, ms * scale / batch,
                est ? "  (est)" : "");
    std::fflush(stdout);
  };

  // AR phase: S steps with and without the cache (steps < 51 scale to 51).
  SampleOptions o;
  o.seed = 1;
  o.greedy = false;
  const int64_t S = std::min<int64_t>(steps, cfg.block_size);
  {
    o.kv_cache = true;
    auto cond = model->condition_embeddings(clip);
    auto gen = at::detail::createCPUGenerator(1);
    long faults = 0;
    const double ms = best_of(repeat, [&] {
      auto cache = model->make_cache(batch, raw);
      torch::Tensor last;
      for (int64_t k = 0; k < S; ++k) {
        const long f0 = minor_faults();
        auto logits = torch::stack(model->step(cache, cond, last), 1).view({batch * kNumParts, kNumClasses});
        last = sample_tokens(logits, o, gen).view({batch, kNumParts});
        if (k > 0) faults += minor_faults() - f0;
      }
    });
    report("AR phase, KV cache", ms, double(cfg.block_size) / S);
    // Page faults show memory that a step takes from the kernel instead of reusing.
    std::printf("  AR steps after the first: %.1f page faults per step\n",
                double(faults) / double(std::max<int64_t>(1, (S - 1) * repeat)));
  }
  if (recompute) {
    auto gen = at::detail::createCPUGenerator(1);
    const double ms2 = best_of(repeat, [&] {
      auto tokens = torch::zeros({batch, kNumParts, cfg.block_size}, torch::kLong);
      for (int64_t k = 0; k < S; ++k) {
        auto out = model->forward_ar(tokens.narrow(2, 0, k), clip);
        std::vector<torch::Tensor> last;
        for (auto& l : out) last.push_back(l.select(1, k));
        auto logits = torch::stack(last, 1).view({batch * kNumParts, kNumClasses});
        tokens.select(2, k).copy_(sample_tokens(logits, o, gen).view({batch, kNumParts}));
      }
    });
    // Recompute cost grows with k, so the first S steps do not scale linearly; report them as is
    // when S < 51.
    if (S == cfg.block_size)
      report("AR phase, recompute (official)", ms2, 1.0);
    else
      std::printf("  AR recompute, first %ld steps       %10.1f ms/batch\n", (long)S, ms2);
  }
  // Refinement: K passes of the bidirectional forward on 50 ids, scaled to 25.
  {
    auto ids = torch::randint(0, kNumCodes, {batch, kNumParts, T}, torch::kLong);
    ids.slice(2, 0, T, 2).fill_(kMaskId);
    const int64_t K = std::min<int64_t>(passes, T / 2);
    ForwardOptions fo;
    const double ms = best_of(repeat, [&] {
      for (int64_t n = 0; n < K; ++n) {
        fo.only_position = 2 * n + 1;
        auto out = model->forward_bi(ids, clip, {}, fo);
        ids.select(2, 2 * n).copy_(torch::stack(out, 1).squeeze(2).argmax(-1));
      }
    });
    report("refinement (25 passes)", ms, double(T / 2) / K);
    if (fast_passes > 0) {
      // The --refine-passes K decoding: K whole-sequence passes (fill_masked's fast path).
      auto fill = torch::zeros({batch, kNumParts, T}, torch::kBool);
      fill.slice(2, 0, T, 2).fill_(true);
      SampleOptions fo2 = o;
      fo2.refine_passes = fast_passes;
      auto gens = sampling_streams(fo2, batch, kRefineSalt);
      const double fast = best_of(repeat, [&] { fill_masked(model, clip, ids, fill, fo2, gens, false); });
      char label[64];
      std::snprintf(label, sizeof label, "refinement (--refine-passes %ld)", (long)fast_passes);
      report(label, fast, 1.0);
    }
    if (K == T / 2 && S == cfg.block_size) {
      const double full = best_of(repeat, [&] { generate(model, clip, o); });
      report("generate, full", full, 1.0);
      o.refine = false;
      const double norefine = best_of(repeat, [&] { generate(model, clip, o); });
      report("generate, --no-refine", norefine, 1.0);
      o.refine = true;
      if (fast_passes > 0) {
        o.refine_passes = fast_passes;
        const double fast = best_of(repeat, [&] { generate(model, clip, o); });
        char label[64];
        std::snprintf(label, sizeof label, "generate, --refine-passes %ld", (long)fast_passes);
        report(label, fast, 1.0);
        o.refine_passes = 0;
      }
      // Edits on 49-token motions: inpainting (all parts, 25 positions) and an arm edit.
      std::vector<EditRequest> reqs(batch);
      for (auto& r : reqs) {
        r.tokens = torch::randint(0, kNumCodes, {kNumParts, 49}, torch::kLong);
        r.windows = task_windows(EditTask::kInpaint, 49);
      }
      const double inpaint = best_of(repeat, [&] { edit_tokens(model, clip, reqs, o); });
      report("edit, inpaint middle 50%", inpaint, 1.0);
      for (auto& r : reqs) {
        r.windows = {{10, 20}};
        r.parts = {part_index("R_Arm"), part_index("L_Arm")};
      }
      const double arms = best_of(repeat, [&] { edit_tokens(model, clip, reqs, o); });
      report("edit, arms over 10 tokens", arms, 1.0);
    }
  }
  return 0;
}

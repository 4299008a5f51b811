// Samples per second of motion::Loader, and how long a training step waits for a batch.
//
//   bench_loader [DATASET_DIR] [--steps N] [--work-ms M]
//
// Without a dataset folder it builds a 300-clip synthetic dataset in a temporary folder first.
// --work-ms simulates a training step of M ms between batches: with prefetch the wait per
// batch should then be ~0.
#include <chrono>
#include <ctime>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <thread>

#include "motion/data/loader.h"
#include "motion/data/normalize.h"
#include "motion/data/synthetic.h"

using Clock = std::chrono::steady_clock;

static double seconds_since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

int main(int argc, char** argv) {
  std::string root;
  int steps = 200;
  double work_ms = 0;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--steps" && i + 1 < argc) steps = std::atoi(argv[++i]);
    else if (a == "--work-ms" && i + 1 < argc) work_ms = std::atof(argv[++i]);
    else root = a;
  }
  if (root.empty()) {
    root = (std::filesystem::temp_directory_path() / "bipo_bench_loader").string();
    motion::synth::SynthOptions opt;
    opt.out_dir = root;
    opt.n_clips = 300;
    opt.seed = 1;
    const auto t = Clock::now();
    const auto rep = motion::synth::build_dataset(opt);
    std::printf("built %lld synthetic clips (%lld rows) in %.2f s at %s\n",
                static_cast<long long>(rep.n_clips), static_cast<long long>(rep.n_rows),
                seconds_since(t), root.c_str());
  }
  const motion::Normalizer norm = motion::Normalizer::load(root + "/Mean.npy", root + "/Std.npy");
  struct Case {
    const char* name;
    motion::LoaderOptions::Mode mode;
    int batch;
    bool mirror;
    int prefetch;
  };
  const Case cases[] = {
      {"vq window 64, batch 256", motion::LoaderOptions::Mode::kFixed, 256, false, 2},
      {"vq window 64, batch 256, mirror", motion::LoaderOptions::Mode::kFixed, 256, true, 2},
      {"vq window 64, batch 256, no prefetch", motion::LoaderOptions::Mode::kFixed, 256, false, 0},
      {"transformer <=196, batch 64", motion::LoaderOptions::Mode::kVariable, 64, false, 2},
  };
  for (const Case& c : cases) {
    motion::LoaderOptions o;
    o.source = root;
    o.split = "all";
    o.batch_size = c.batch;
    o.mode = c.mode;
    o.mirror = c.mirror;
    o.prefetch = c.prefetch;
    o.normalizer = norm;
    o.seed = 1;
    const auto t_load = Clock::now();
    motion::Loader loader(o);
    const double load_s = seconds_since(t_load);
    loader.next();  // warm up
    double wait = 0, max_wait = 0;
    const auto t0 = Clock::now();
    const std::clock_t c0 = std::clock();
    for (int s = 0; s < steps; ++s) {
      if (work_ms > 0) std::this_thread::sleep_for(std::chrono::duration<double, std::milli>(work_ms));
      const auto tw = Clock::now();
      const motion::Batch b = loader.next();
      const double w = seconds_since(tw);
      wait += w;
      max_wait = std::max(max_wait, w);
    }
    const double total = seconds_since(t0);
    const double cpu = static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC;
    std::printf("%-40s load %.2f s (%lld clips)  %8.0f samples/s  %8.0f samples/cpu-s  wait/step %.3f ms (max %.3f)\n",
                c.name, load_s, static_cast<long long>(loader.n_clips()),
                steps * static_cast<double>(c.batch) / (total - (work_ms > 0 ? steps * work_ms / 1000 : 0)),
                steps * static_cast<double>(c.batch) / cpu,
                1000 * wait / steps, 1000 * max_wait);
  }
  return 0;
}

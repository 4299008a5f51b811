// Part VQ-VAE encode / decode of one 196-frame clip at the paper configuration (random weights),
// and tokenize / detokenize throughput in clips/s, under several thread settings.
// Usage: bench_tokenizer_torch [reps=30]
#include <dlfcn.h>
#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <vector>

#include "bipo/tokenizer.h"
#include "bipo/convert.h"

namespace {

double median_ms(int reps, const std::function<void()>& f) {
  f();  // warm-up
  f();
  std::vector<double> t;
  for (int i = 0; i < reps; ++i) {
    const auto a = std::chrono::steady_clock::now();
    f();
    t.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - a).count());
  }
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}

// OpenBLAS keeps its own pool; set it through the symbol when the library is loaded.
bool set_blas_threads(int n) {
  using Fn = void (*)(int);
  auto f = reinterpret_cast<Fn>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads"));
  if (!f) return false;
  f(n);
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  const int reps = argc > 1 ? std::atoi(argv[1]) : 30;
  torch::manual_seed(0);
  motion::Normalizer norm;
  norm.mean = motion::FloatArray({263});
  norm.std = motion::FloatArray({263}, std::vector<float>(263, 1.0f));
  bipo::Tokenizer tok(bipo::VQConfig::paper(), norm);
  auto net = tok.net();
  net->eval();
  torch::NoGradGuard ng;
  std::vector<torch::Tensor> parts;
  for (const auto& p : tok.config().parts) parts.push_back(torch::randn({1, 196, p.input_dim}));
  // Codebooks from encoder outputs so that quantization is realistic.
  const auto lat = net->encode_latent(parts);
  for (size_t p = 0; p < lat.size(); ++p) {
    const auto flat = lat[p].permute({0, 2, 1}).reshape({-1, lat[p].size(1)});
    net->vqvae->quant[p]->codebook().copy_(flat.index_select(0, torch::randint(flat.size(0), {512}, torch::kInt64)) +
                                           0.1 * torch::randn({512, flat.size(1)}));
  }
  const auto idx = net->encode(parts);
  std::vector<motion::FloatArray> clips;
  for (int i = 0; i < 32; ++i) clips.push_back(bipo::to_float_array(torch::randn({196, 263})));
  const auto codes = tok.tokenize(clips);

  fmt::print("paper config, 196 frames, batch 1, medians of {} runs; torch {} threads default\n", reps,
             torch::get_num_threads());
  fmt::print("{:>14} {:>12} {:>12} {:>16} {:>18} {:>18}\n", "torch/blas", "encode ms", "decode ms",
             "tokenize clip/s", "tokenize32 clip/s", "detokenize32 clip/s");
  for (auto [tt, bt] : {std::pair{1, 1}, {1, 2}, {2, 1}, {2, 2}}) {
    torch::set_num_threads(tt);
    const bool blas = set_blas_threads(bt);
    const double enc = median_ms(reps, [&] { net->encode(parts); });
    const double dec = median_ms(reps, [&] { net->decode(idx); });
    const double tok1 = median_ms(reps, [&] { tok.tokenize(clips[0]); });
    const double tok32 = median_ms(std::max(3, reps / 5), [&] { tok.tokenize(clips); });
    const double det32 = median_ms(std::max(3, reps / 5), [&] { tok.detokenize(codes); });
    fmt::print("{:>14} {:>12.2f} {:>12.2f} {:>16.1f} {:>18.1f} {:>18.1f}\n",
               fmt::format("{}/{}", tt, blas ? std::to_string(bt) : "?"), enc, dec, 1000.0 / tok1,
               32000.0 / tok32, 32000.0 / det32);
  }
  return 0;
}

#include "common/bipo/model_args.h"

#include <fmt/format.h>

#include <filesystem>

#include "bipo/device.h"
#include "bipo/threads.h"
#include "bipo/error.h"
#include "common/app.h"

namespace app {

void add_model_options(CLI::App& cli, CommonOptions& o, ModelOptions& m) {
  add_model(cli, o)->description("BiPO transformer (default: " + bipo::default_model_path() + ")");
  cli.add_option("--tokenizer", m.tokenizer, "Tokenizer of the model (default: the one the model records, beside it)")
      ->type_name("FILE")
      ->check(CLI::ExistingFile);
  cli.add_option("--text-encoder", m.text_encoder,
                 "Text encoder: builtin, builtin:PATH, clip:PATH, clip-state:PATH (default: the one the model "
                 "was trained with)");
  cli.add_option("--clip-vocab", m.clip_vocab,
                 "CLIP BPE vocabulary bpe_simple_vocab_16e6.txt.gz (default: beside the clip:PATH weights)")
      ->type_name("FILE")
      ->check(CLI::ExistingFile);
  cli.add_option("--n-head", m.n_head, "Attention heads, for official .pth checkpoints (default 16)");
}

void add_sample_options(CLI::App& cli, bipo::SampleOptions& so, const std::string& no_refine_help) {
  cli.add_flag("--greedy", so.greedy, "Argmax decoding instead of sampling");
  cli.add_option("--temperature", so.temperature, "Softmax temperature")->check(CLI::PositiveNumber);
  cli.add_option("--top-k", so.top_k, "Sample among the k most likely tokens (0 = off)")->check(CLI::Range(0, 513));
  cli.add_flag_callback("--no-refine", [&so] { so.refine = false; }, no_refine_help);
  add_refine_passes(cli, so.refine_passes);
}

CLI::Option* add_refine_passes(CLI::App& cli, int64_t& passes) {
  return cli
      .add_option("--refine-passes", passes,
                  "Faster refinement, NOT the official decoding: K passes over the whole sequence, each filling "
                  "the most confident of the masked positions (0 = the official one pass per position; "
                  "docs/generation.md measures K = 5)")
      ->check(CLI::Range(0, 512))
      ->type_name("K");
}

CLI::Option* add_output_kind(CLI::App& cli, ModelOptions& m, const std::string& help) {
  return cli.add_option("--as", m.output, help)->check(CLI::IsMember({"tokens", "features", "joints"}));
}

CLI::Option* add_tokenizer_model(CLI::App& cli, CommonOptions& o, const std::string& help) {
  return add_model(cli, o)->description(help + " (default: " + bipo::default_tokenizer_path() + ")");
}

void apply_threads(const CommonOptions& o) {
  if (o.threads <= 0) return;
  // torch's intra-op pool and the pool that runs the six parts of a transformer forward
  // (bipo/threads.h; it gives every part one BLAS thread). OpenBLAS's own pool follows
  // OPENBLAS_NUM_THREADS: with 2 torch and 2 BLAS threads the VQ decoder's output bytes change.
  bipo::set_torch_threads(o.threads);
  bipo::set_part_threads(std::min(o.threads, 6));
}

bipo::Model load_model(const CommonOptions& o, const ModelOptions& m) {
  bipo::keep_freed_memory();
  return bipo::load_model(o.model, m.tokenizer, m.output != "tokens", m.n_head);
}

std::shared_ptr<bipo::TextEncoder> make_text_encoder(const bipo::Model& model, const ModelOptions& m) {
  std::string mismatch;
  std::shared_ptr<bipo::TextEncoder> enc = model.make_text_encoder(m.text_encoder, m.clip_vocab, "cpu", &mismatch);
  if (!mismatch.empty()) warn("{}", mismatch);
  return enc;
}

bipo::Tokenizer load_tokenizer(const CommonOptions& o) {
  std::string path = o.model;
  if (path.empty()) {
    path = bipo::default_tokenizer_path();
    if (!std::filesystem::exists(path))
      throw bipo::Error(fmt::format("no default tokenizer '{}' (set BIPO_MODELS_DIR or give -m FILE.tok)", path));
  }
  return bipo::Tokenizer::load(path, bipo::parse_device(o.device));
}

void add_dist_options(CLI::App& cli, DistOptions& d) {
  cli.add_option("--dist-url", d.url,
                 "Rendezvous tcp://HOST:PORT of a multi-process run when MASTER_ADDR/MASTER_PORT are not set "
                 "(srun); torchrun sets RANK, WORLD_SIZE, MASTER_ADDR and MASTER_PORT (docs/distributed.md)")
      ->type_name("URL");
  cli.add_option("--dist-timeout", d.timeout,
                 "Seconds a rank waits for the others (rendezvous, every collective) before it stops with an error")
      ->check(CLI::PositiveNumber);
}

std::shared_ptr<bipo::DistGroup> join_dist(const DistOptions& d) {
  const auto env = bipo::detect_dist_env(d.url);
  if (!env.distributed()) return nullptr;
  info("rank {} of {} ({}), rendezvous {}:{}", env.rank, env.world_size, env.source, env.master_addr,
       env.master_port);
  return std::make_shared<bipo::DistGroup>(
      env, std::chrono::milliseconds(static_cast<int64_t>(d.timeout * 1000)));
}

}  // namespace app

// bipo::run_transformer_training: a whole run on token records, the run folder it writes, and
// an exact resume.
#include "bipo_train/transformer_run.h"

#include <catch2/catch.hpp>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>

#include "bipo/error.h"
#include "bipo/state_dict.h"
#include "bipo/token_io.h"
#include "motion/stream/record_source.h"
#include "test_data.h"

using namespace bipo;
namespace fs = std::filesystem;

namespace {

void write_tokens(const std::string& path, int n, uint64_t seed) {
  motion::RecordSink sink(path);
  auto g = at::detail::createCPUGenerator(seed);
  for (int i = 0; i < n; ++i) {
    auto r = record_from_tokens(fmt::format("clip{}", i), torch::randint(0, kNumCodes, {kNumParts, 4 + i % 5}, g,
                                                                        torch::kLong));
    r.captions = {i % 2 ? "a person walks forward" : "a person waves with the left hand", "someone moves"};
    sink.write(r);
  }
  sink.close();
}

TransformerRunOptions tiny_run(const bipo_test::ScopedTempDir& dir, const std::string& name, int64_t iters) {
  TransformerRunOptions o;
  o.input = dir / "train.bipo";
  o.val_input = dir / "val.bipo";
  o.output = dir / (name + ".safetensors");
  o.cache_dir = dir / "cache";
  o.config.embed_dim = 8;
  o.config.num_layers = 1;
  o.config.n_head = 1;
  o.iters = iters;
  o.batch = 3;
  o.save_every = 2;
  o.log_every = 1;
  o.seed = 11;
  return o;
}

int count_lines(const std::string& path) {
  std::ifstream f(path);
  int n = 0;
  for (std::string line; std::getline(f, line);) ++n;
  return n;
}

}  // namespace

TEST_CASE("run_transformer_training writes the run folder, and a resume continues exactly", "[transformer_run]") {
  const bipo_test::ScopedTempDir dir("transformer_run_test");
  write_tokens(dir / "train.bipo", 6, 1);
  write_tokens(dir / "val.bipo", 3, 2);

  std::vector<std::string> logs;
  auto straight = tiny_run(dir, "straight", 4);
  straight.log = [&](const std::string& m) { logs.push_back(m); };
  int64_t reports = 0;
  straight.progress = [&](const TransformerRunProgress& p) { reports += p.iteration <= p.iters; };
  const auto r = run_transformer_training(straight);
  CHECK(r.iterations == 4);
  CHECK(std::isfinite(r.best_val_loss));
  CHECK(reports == 4);
  const fs::path run = straight.output + ".run";
  for (const char* f : {"last.safetensors", "last.state", "best.safetensors", "log.csv", "loss.png"})
    CHECK(fs::exists(run / f));
  CHECK(count_lines((run / "log.csv").string()) == 1 + 4);
  CHECK(std::any_of(logs.begin(), logs.end(), [](const std::string& m) { return m.find("validation at 4") == 0; }));

  // 2 iterations, then a resume to 4: the same weights as the straight run.
  auto first = tiny_run(dir, "resumed", 2);
  run_transformer_training(first);
  auto second = tiny_run(dir, "resumed", 4);
  second.resume = true;
  second.iters_given = true;
  second.seed = 999;  // the recorded recipe wins
  run_transformer_training(second);
  const auto a = read_safetensors((run / "last.safetensors").string());
  const auto b = read_safetensors(dir / "resumed.safetensors.run/last.safetensors");
  REQUIRE(a.tensors.size() == b.tensors.size());
  for (const auto& [k, t] : a.tensors) CHECK(torch::equal(t, b.tensors.at(k)));

  auto missing = tiny_run(dir, "nothing", 2);
  missing.resume = true;
  CHECK_THROWS_WITH(run_transformer_training(missing), Catch::Contains("--resume:") && Catch::Contains("missing"));
  auto bad = tiny_run(dir, "bad", 0);
  CHECK_THROWS_WITH(run_transformer_training(bad), Catch::Contains("iters (0)"));
}

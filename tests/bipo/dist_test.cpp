// Data-parallel training (bipo/dist.h): the environment, the batch slices, and whole runs of the
// trainers as 1 and 2 processes on 127.0.0.1 (scripts/dist_local.sh), compared weight by weight.
// Every launch is bounded by `timeout`.
#include "bipo/dist.h"

#include <catch2/catch.hpp>
#include <fmt/format.h>
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>

#include "bipo/error.h"
#include "bipo/state_dict.h"
#include "bipo/token_io.h"
#include "bipo/tokenizer.h"
#include "bipo/transformer.h"
#include "motion/stream/record_source.h"
#include "motion/stream/record_stream.h"
#include "test_data.h"

using namespace bipo;
namespace fs = std::filesystem;

namespace {

struct EnvGuard {  // sets variables for one scope
  std::vector<std::string> names;
  void set(const std::string& k, const std::string& v) {
    setenv(k.c_str(), v.c_str(), 1);
    names.push_back(k);
  }
  ~EnvGuard() {
    for (const auto& k : names) unsetenv(k.c_str());
  }
};

std::string bin(const std::string& tool) { return bipo_test::binary_dir() + "/bin/" + tool; }

int port_for(int k) { return 20000 + static_cast<int>((getpid() * 7 + k * 131) % 19000); }

// Runs `cmd` under sh with a time limit; returns the exit status, the output in *out.
int sh(const std::string& cmd, std::string* out = nullptr, int seconds = 120) {
  const std::string log = fmt::format("{}/tmp/dist_test_{}.log", bipo_test::binary_dir(), getpid());
  const int rc = std::system(fmt::format("timeout {} sh -c '{}' > {} 2>&1", seconds, cmd, log).c_str());
  std::ifstream f(log);
  std::stringstream ss;
  ss << f.rdbuf();
  if (out) *out = ss.str();
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

void write_tokens(const std::string& path, int n, uint64_t seed) {
  motion::RecordSink sink(path);
  auto g = at::detail::createCPUGenerator(seed);
  for (int i = 0; i < n; ++i) {
    auto r = record_from_tokens(fmt::format("clip{}", i),
                                torch::randint(0, kNumCodes, {kNumParts, 4 + i % 5}, g, torch::kLong));
    r.captions = {i % 2 ? "a person walks forward" : "a person waves with the left hand", "someone moves"};
    sink.write(r);
  }
  sink.close();
}

double max_abs_diff(const std::string& a, const std::string& b) {
  const auto x = read_safetensors(a), y = read_safetensors(b);
  REQUIRE(x.tensors.size() == y.tensors.size());
  double worst = 0;
  for (const auto& [k, t] : x.tensors) {
    REQUIRE(y.tensors.count(k));
    worst = std::max(worst, (t.to(torch::kDouble) - y.tensors.at(k).to(torch::kDouble)).abs().max().item<double>());
  }
  return worst;
}

}  // namespace

TEST_CASE("detect_dist_env reads torchrun's and Slurm's variables", "[dist]") {
  {
    EnvGuard g;
    g.set("RANK", "1"), g.set("WORLD_SIZE", "4"), g.set("LOCAL_RANK", "1");
    g.set("MASTER_ADDR", "10.0.0.7"), g.set("MASTER_PORT", "29500");
    const auto e = detect_dist_env();
    CHECK(e.rank == 1);
    CHECK(e.world_size == 4);
    CHECK(e.local_rank == 1);
    CHECK(e.master_addr == "10.0.0.7");
    CHECK(e.master_port == 29500);
    CHECK(e.source == "torchrun");
  }
  {
    EnvGuard g;
    g.set("SLURM_PROCID", "3"), g.set("SLURM_NTASKS", "8"), g.set("SLURM_LOCALID", "1");
    const auto e = detect_dist_env("tcp://node01:23456");
    CHECK(e.rank == 3);
    CHECK(e.world_size == 8);
    CHECK(e.master_addr == "node01");
    CHECK(e.master_port == 23456);
    CHECK(e.source == "slurm");
    CHECK_THROWS_WITH(detect_dist_env("node01:23456"), Catch::Contains("expected tcp://HOST:PORT"));
  }
  {
    EnvGuard g;
    g.set("SLURM_PROCID", "0"), g.set("SLURM_NTASKS", "2");
    CHECK_THROWS_WITH(detect_dist_env(), Catch::Contains("set MASTER_ADDR and MASTER_PORT, or give --dist-url"));
    g.set("RANK", "2"), g.set("WORLD_SIZE", "2");
    CHECK_THROWS_WITH(detect_dist_env(), Catch::Contains("$RANK: expected a whole number in [0, 1], got '2'"));
  }
  CHECK_FALSE(detect_dist_env().distributed());
  CHECK_FALSE(detect_dist_env("tcp://h:1").distributed());
}

TEST_CASE("rank_slice splits a batch into ordered, disjoint, covering slices", "[dist]") {
  for (int world : {1, 2, 3, 5})
    for (int64_t n : {5, 6, 64}) {
      int64_t next = 0;
      for (int r = 0; r < world; ++r) {
        const auto [b, e] = rank_slice(n, r, world);
        CHECK(b == next);
        CHECK(e - b >= n / world);
        next = e;
      }
      CHECK(next == n);
    }
}

TEST_CASE("a busy rendezvous port is a clear error", "[dist]") {
  DistEnv e;
  e.rank = 0, e.world_size = 2, e.master_addr = "127.0.0.1", e.master_port = port_for(1);
  // A listener on the port: rank 0's store cannot bind it.
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  REQUIRE(fd >= 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(e.master_port));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  REQUIRE(bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0);
  REQUIRE(listen(fd, 4) == 0);
  CHECK_THROWS_WITH(DistGroup(e, std::chrono::milliseconds(3000)),
                    Catch::Contains(fmt::format("rank 0 cannot serve the rendezvous on 127.0.0.1:{}", e.master_port)));
  close(fd);
  e.rank = 1, e.master_port = port_for(2);  // nobody serves it
  CHECK_THROWS_WITH(DistGroup(e, std::chrono::milliseconds(1500)),
                    Catch::Contains(fmt::format("rank 1 cannot reach the rendezvous on 127.0.0.1:{}", e.master_port)));
}

TEST_CASE("motion-train-bipo on 2 ranks is the same training as on 1 rank", "[dist]") {
  if (!fs::exists(bin("motion-train-bipo"))) bipo_test::skip("motion-train-bipo is not built");
  const bipo_test::ScopedTempDir dir("dist_test_bipo");
  write_tokens(dir / "train.bipo", 10, 1);
  write_tokens(dir / "val.bipo", 3, 2);
  const std::string common = fmt::format(
      "{} {} --val {} --cache-dir {} --embed-dim 8 --layers 1 --heads 2 --dropout 0 --batch 4 "
      "--save-every 2 --seed 5 --threads 1 --log-level warn --dist-timeout 30",
      bin("motion-train-bipo"), dir / "train.bipo", dir / "val.bipo", dir / "cache");
  const std::string launch = bipo_test::source_dir() + "/scripts/dist_local.sh";
  std::string out;
  REQUIRE(sh(fmt::format("OMP_NUM_THREADS=1 {} -o {} --iters 4", common, dir / "one.safetensors"), &out) == 0);
  INFO(out);
  REQUIRE(sh(fmt::format("{} 2 --port {} -- {} -o {} --iters 4", launch, port_for(3), common, dir / "two.safetensors"),
             &out) == 0);
  // The weights after 4 steps (pkeep corruption, bidirectional masking and occlusion on).
  CHECK(max_abs_diff(dir / "one.safetensors.run/last.safetensors", dir / "two.safetensors.run/last.safetensors") <
        1e-5);

  // Exact resume on 2 ranks: 2 steps, then on to 4.
  REQUIRE(sh(fmt::format("{} 2 --port {} -- {} -o {} --iters 2", launch, port_for(4), common,
                         dir / "resumed.safetensors"), &out) == 0);
  REQUIRE(sh(fmt::format("{} 2 --port {} -- {} -o {} --iters 4 --resume", launch, port_for(5), common,
                         dir / "resumed.safetensors"), &out) == 0);
  CHECK(max_abs_diff(dir / "two.safetensors.run/last.safetensors", dir / "resumed.safetensors.run/last.safetensors") ==
        0.0);

  // A rank started with other flags stops both with one line naming the difference.
  const std::string mismatch = fmt::format(
      "RANK=0 WORLD_SIZE=2 MASTER_ADDR=127.0.0.1 MASTER_PORT={p} {c} -o {o} --iters 4 & "
      "RANK=1 WORLD_SIZE=2 MASTER_ADDR=127.0.0.1 MASTER_PORT={p} {c} -o {o} --iters 4 --lr 0.5; r1=$?; wait $!; r0=$?; "
      "echo \"exit $r0 $r1\"",
      fmt::arg("p", port_for(6)), fmt::arg("c", common), fmt::arg("o", dir / "bad.safetensors"));
  sh(mismatch, &out);
  CHECK_THAT(out, Catch::Contains("rank 1 was started with other flags or data than rank 0: 'lr'"));
  CHECK_THAT(out, Catch::Contains("exit 1 1"));
}

TEST_CASE("a killed rank makes the others exit non-zero within the timeout, naming it", "[dist]") {
  if (!fs::exists(bin("motion-train-bipo"))) bipo_test::skip("motion-train-bipo is not built");
  const bipo_test::ScopedTempDir dir("dist_test_kill");
  write_tokens(dir / "train.bipo", 10, 1);
  const std::string cmd = fmt::format(
      "{} {} --cache-dir {} --embed-dim 8 --layers 1 --heads 2 --iters 100000 --batch 4 --save-every 50 "
      "--threads 1 --log-level warn --dist-timeout 10 -o {}",
      bin("motion-train-bipo"), dir / "train.bipo", dir / "cache", dir / "k.safetensors");
  const std::string script = fmt::format(
      "export WORLD_SIZE=2 MASTER_ADDR=127.0.0.1 MASTER_PORT={p} OMP_NUM_THREADS=1; "
      "RANK=0 {c} & p0=$!; RANK=1 {c} & p1=$!; "
      "for i in $(seq 100); do [ -s {run}/log.csv ] && break; sleep 0.2; done; sleep 1; "
      "kill -9 $p1; start=$(date +%s); wait $p0; r0=$?; echo \"rank0 exit $r0 after $(( $(date +%s) - start )) s\"",
      fmt::arg("p", port_for(7)), fmt::arg("c", cmd), fmt::arg("run", dir / "k.safetensors.run"));
  std::string out;
  sh(script, &out, 90);
  INFO(out);
  const auto at = out.find("rank0 exit ");
  REQUIRE(at != std::string::npos);
  int status = -1, seconds = -1;
  REQUIRE(std::sscanf(out.c_str() + at, "rank0 exit %d after %d s", &status, &seconds) == 2);
  CHECK(status != 0);
  CHECK(seconds <= 15);  // --dist-timeout 10 bounds it; a dead peer is seen at once
  CHECK_THAT(out, Catch::Contains("lost rank 1"));
  // The checkpoints that exist are whole: they load.
  for (const char* f : {"last.safetensors"})
    if (fs::exists(dir / ("k.safetensors.run/" + std::string(f))))
      CHECK_NOTHROW(read_safetensors(dir / ("k.safetensors.run/" + std::string(f))));
}

TEST_CASE("motion-train-vq on 2 ranks gives the weights and codebooks of 1 rank", "[dist]") {
  if (!fs::exists(bin("motion-train-vq")) || !fs::exists(bin("motion-synth")))
    bipo_test::skip("motion-train-vq or motion-synth is not built");
  const bipo_test::ScopedTempDir dir("dist_test_vq");
  std::string out;
  REQUIRE(sh(fmt::format("{} --small -q -o {}", bin("motion-synth"), dir / "data"), &out) == 0);
  // Warm-up 2 and 3 more iterations: the codebook initialization, EMA updates and dead-code
  // resets all see the global batch.
  const std::string common = fmt::format(
      "{} {} --root-width 8 --width 8 --codes 64 --depth 1 --window 32 --warmup 2 --iters 3 "
      "--eval-every 5 --val-split test --val-clips 4 --threads 1 --log-level warn --dist-timeout 30",
      bin("motion-train-vq"), dir / "data");
  const std::string launch = bipo_test::source_dir() + "/scripts/dist_local.sh";
  REQUIRE(sh(fmt::format("OMP_NUM_THREADS=1 {} -o {} --batch 4", common, dir / "one"), &out) == 0);
  INFO(out);
  REQUIRE(sh(fmt::format("{} 2 --port {} -- {} -o {} --batch 4", launch, port_for(8), common, dir / "two"), &out) == 0);
  CHECK(max_abs_diff(dir / "one/last.tok", dir / "two/last.tok") < 1e-5);
  const auto a = read_safetensors(dir / "one/last.tok"), b = read_safetensors(dir / "two/last.tok");
  int n_codebooks = 0;
  for (const auto& [k, t] : a.tensors)
    if (k.find("codebook") != std::string::npos) {
      ++n_codebooks;
      CHECK((t - b.tensors.at(k)).abs().max().item<double>() < 1e-5);
    }
  CHECK(n_codebooks == kNumParts);
  // A batch that does not split evenly is refused on every rank.
  sh(fmt::format("{} 2 --port {} -- {} -o {} --batch 5", launch, port_for(9), common, dir / "odd"), &out);
  CHECK_THAT(out, Catch::Contains("--batch 5 is not a multiple of the 2 ranks"));
}

TEST_CASE("motion-train-text on 2 and 3 ranks is the same training as on 1 rank", "[dist]") {
  if (!fs::exists(bin("motion-train-text")) || !fs::exists(bin("motion-synth")))
    bipo_test::skip("motion-train-text or motion-synth is not built");
  const bipo_test::ScopedTempDir dir("dist_test_text");
  std::string out;
  REQUIRE(sh(fmt::format("{} --small -q -o {}", bin("motion-synth"), dir / "data"), &out) == 0);
  // Batches of 8 split 4+4 and 3+3+2, and the epoch's last, short batch splits too; the InfoNCE
  // negatives cross the ranks through the gathered embeddings. Word dropout and crops stay on.
  const std::string common = fmt::format(
      "{} --data {} --epochs 1 --batch-size 8 --hidden 16 --embed 16 --motion-hidden 16 --max-frames 40 "
      "--seed 3 --threads 1 --eval-split \"\" --dist-timeout 30",
      bin("motion-train-text"), dir / "data");
  const std::string launch = bipo_test::source_dir() + "/scripts/dist_local.sh";
  REQUIRE(sh(fmt::format("OMP_NUM_THREADS=1 {} -o {}", common, dir / "one.safetensors"), &out) == 0);
  INFO(out);
  REQUIRE(sh(fmt::format("{} 2 --port {} -- {} -o {}", launch, port_for(20), common, dir / "two.safetensors"), &out) == 0);
  CHECK(max_abs_diff(dir / "one.safetensors", dir / "two.safetensors") < 1e-5);
  REQUIRE(sh(fmt::format("{} 3 --port {} -- {} -o {}", launch, port_for(21), common, dir / "three.safetensors"), &out) ==
          0);
  // Uneven 3+3+2 slices change the float summation order more; Adam's per-element scaling shows
  // it in one weight of the 15 steps at about 1.1e-5.
  CHECK(max_abs_diff(dir / "one.safetensors", dir / "three.safetensors") < 5e-5);
  // Other data on one rank is refused on every rank.
  const std::string mismatch = fmt::format(
      "RANK=0 WORLD_SIZE=2 MASTER_ADDR=127.0.0.1 MASTER_PORT={p} {c} -o {o} & "
      "RANK=1 WORLD_SIZE=2 MASTER_ADDR=127.0.0.1 MASTER_PORT={p} {c} -o {o} --temperature 0.5; r1=$?; wait $!; r0=$?; "
      "echo \"exit $r0 $r1\"",
      fmt::arg("p", port_for(22)), fmt::arg("c", common), fmt::arg("o", dir / "bad.safetensors"));
  sh(mismatch, &out);
  CHECK_THAT(out, Catch::Contains("rank 1 was started with other flags or data than rank 0: 'temperature'"));
  CHECK_THAT(out, Catch::Contains("exit 1 1"));
  CHECK_FALSE(fs::exists(dir / "bad.safetensors"));
}

TEST_CASE("motion-train-eval on 2 ranks (dropout 0) is the same training as on 1 rank", "[dist]") {
  if (!fs::exists(bin("motion-train-eval")) || !fs::exists(bin("motion-synth")))
    bipo_test::skip("motion-train-eval or motion-synth is not built");
  const bipo_test::ScopedTempDir dir("dist_test_eval");
  std::string out;
  REQUIRE(sh(fmt::format("{} --small -q -o {}", bin("motion-synth"), dir / "data"), &out) == 0);
  // An odd auto-encoder batch (3+2 rows) and a matching batch of 4 whose shifted negatives pair
  // rows of different ranks.
  const std::string common = fmt::format(
      "{} --data {} --size small --word-dim 8 --decomp-iters 3 --decomp-batch 5 --match-iters 3 --batch-size 4 "
      "--margin 0.5 --log-every 1 --dropout 0 --dist-timeout 30",
      bin("motion-train-eval"), dir / "data");
  const std::string launch = bipo_test::source_dir() + "/scripts/dist_local.sh";
  REQUIRE(sh(fmt::format("OMP_NUM_THREADS=1 {} -o {}", common, dir / "one.safetensors"), &out) == 0);
  INFO(out);
  REQUIRE(sh(fmt::format("{} 2 --port {} -- {} -o {}", launch, port_for(23), common, dir / "two.safetensors"), &out) == 0);
  CHECK(max_abs_diff(dir / "one.safetensors", dir / "two.safetensors") < 1e-5);
  CHECK_THAT(out, !Catch::Contains("[rank 1] movement"));  // rank 0 alone reports
}

TEST_CASE("motion-eval on 2 and 3 ranks prints the 1-rank table byte for byte", "[dist]") {
  if (!fs::exists(bin("motion-eval")) || !fs::exists(bin("motion-synth")))
    bipo_test::skip("motion-eval or motion-synth is not built");
  const std::string models = bipo_test::source_dir() + "/models";
  if (!fs::exists(models + "/bipo.safetensors") || !fs::exists(models + "/evaluator.safetensors"))
    bipo_test::skip("the shipped models are absent");
  const bipo_test::ScopedTempDir dir("dist_test_eval_table");
  std::string out;
  REQUIRE(sh(fmt::format("{} --small -q -o {}", bin("motion-synth"), dir / "data"), &out) == 0);
  // 4 batches a repeat over 3 repeats: the ranks own batches across repeat boundaries, and 3
  // ranks own 2, 1 and 1 of them.
  const std::string common = fmt::format(
      "cd {} && {} --data {} --split test --batch-size 2 --repeats 3 --mm off --diversity-times 4 --seed 7 "
      "--threads 1 --json --dist-timeout 60",
      bipo_test::source_dir(), bin("motion-eval"), dir / "data");
  const std::string launch = bipo_test::source_dir() + "/scripts/dist_local.sh";
  REQUIRE(sh(fmt::format("OMP_NUM_THREADS=1 {} -o {}", common, dir / "one.json"), &out) == 0);
  INFO(out);
  const auto read = [](const std::string& p) {
    std::ifstream f(p);
    return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  };
  const std::string one = read(dir / "one.json");
  REQUIRE_THAT(one, Catch::Contains("\"method\": \"BiPO"));
  for (int n : {2, 3}) {
    const std::string o = dir / fmt::format("n{}.json", n);
    REQUIRE(sh(fmt::format("{} {} --port {} -- sh -c \"{} -o {}\"", launch, n, port_for(30 + n), common, o), &out) == 0);
    CHECK(read(o) == one);
  }  // A checkpoint rank 0 cannot use stops every rank at once with rank 0's message, not after the
  // group's timeout: two ranks started by hand (no launcher to stop the other), each with its log.
  {
    std::ofstream(dir / "empty.ckpt").close();
    const std::string ck = common + " --checkpoint " + dir / "empty.ckpt";
    const int port = port_for(40);
    std::string cmd;
    for (int r = 0; r < 2; ++r)
      cmd += fmt::format("RANK={} WORLD_SIZE=2 LOCAL_RANK={} MASTER_ADDR=127.0.0.1 MASTER_PORT={} OMP_NUM_THREADS=1 "
                         "sh -c \"{} -o {}\" 2> {} & ",
                         r, r, port, ck, dir / fmt::format("e{}.json", r), dir / fmt::format("e{}.err", r));
    const auto t0 = std::chrono::steady_clock::now();
    sh(cmd + "wait", &out, 90);
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    for (int r = 0; r < 2; ++r) {
      const std::string err = read(dir / fmt::format("e{}.err", r));
      INFO("rank " << r << ": " << err);
      CHECK_THAT(err, Catch::Contains("empty.ckpt': the evaluation checkpoint is empty"));
      CHECK(!fs::exists(dir / fmt::format("e{}.json", r)));
    }
    CHECK(secs < 50);  // --dist-timeout 60
  }
}

namespace {

// A tiny transformer (builtin text, 512-dim) and its tokenizer, saved as a model folder.
std::string tiny_model_dir(const bipo_test::ScopedTempDir& dir) {
  torch::manual_seed(3);
  VQConfig vq = VQConfig::uniform(4, 4, kNumCodes);
  vq.depth = 1;
  motion::Normalizer n;
  n.mean = motion::FloatArray({263});
  n.std = motion::FloatArray({263}, std::vector<float>(263, 1.0f));
  const Tokenizer tok(vq, n);
  tok.save(dir / "tokenizer.tok");
  TransformerConfig c;
  c.embed_dim = 16, c.num_layers = 1, c.n_head = 2, c.block_size = 11, c.clip_dim = 512;
  BipoTransformer t(c);
  save_transformer(dir / "bipo.safetensors", t,
                   {{"tokenizer", tok.hash()}, {"tokenizer_file", "tokenizer.tok"}, {"text_encoder", "builtin"}});
  return dir / "bipo.safetensors";
}

std::vector<uint8_t> stream_bytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::vector<uint8_t> b((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  return motion::encode_record_stream(motion::decode_record_stream(b.data(), b.size(), path));
}

}  // namespace

TEST_CASE("batch jobs: --shard I/N concatenated is the whole output, and --batch does not change it", "[dist]") {
  for (const char* t : {"motion-generate", "motion-edit", "motion-tokenize", "motion-features"})
    if (!fs::exists(bin(t))) bipo_test::skip(std::string(t) + " is not built");
  const bipo_test::ScopedTempDir dir("dist_test_shard");
  const std::string model = tiny_model_dir(dir);
  std::string out;
  {
    std::ofstream f(dir / "prompts.txt");
    for (const char* p : {"a person walks forward", "a person jumps#16", "a person waves", "someone runs",
                          "a person kicks#24"})
      f << p << "\n";
  }
  const std::string gen = fmt::format("{} --model {} --text-file {} --samples 2 --seed 9 --as tokens --threads 1",
                                      bin("motion-generate"), model, dir / "prompts.txt");
  REQUIRE(sh(fmt::format("{} --batch 32 -o {}", gen, dir / "all.bipo"), &out) == 0);
  INFO(out);
  REQUIRE(sh(fmt::format("{} --batch 3 -o {}", gen, dir / "b3.bipo"), &out) == 0);
  CHECK(stream_bytes(dir / "all.bipo") == stream_bytes(dir / "b3.bipo"));
  REQUIRE(sh(fmt::format("{g} --shard 0/2 -o {d}/s0.bipo && {g} --shard 1/2 -o {d}/s1.bipo && "
                         "cat {d}/s0.bipo {d}/s1.bipo > {d}/cat.bipo",
                         fmt::arg("g", gen), fmt::arg("d", dir.path)),
             &out) == 0);
  CHECK(stream_bytes(dir / "all.bipo") == stream_bytes(dir / "cat.bipo"));
  // The shard also comes from torchrun's variables.
  REQUIRE(sh(fmt::format("RANK=1 WORLD_SIZE=2 {} -o {}", gen, dir / "r1.bipo"), &out) == 0);
  CHECK(stream_bytes(dir / "s1.bipo") == stream_bytes(dir / "r1.bipo"));

  // Editing the generated motions (features): the same with 1 and 3 shards and batch sizes.
  REQUIRE(sh(fmt::format("{} {} -m {} -o {}", bin("motion-detokenize"), dir / "all.bipo", dir / "tokenizer.tok",
                         dir / "feats.bipo"), &out) == 0);
  const std::string edit = fmt::format("{} {} --model {} --inpaint --seed 4 --threads 1", bin("motion-edit"),
                                       dir / "feats.bipo", model);
  REQUIRE(sh(fmt::format("{} --batch 4 -o {}", edit, dir / "e_all.bipo"), &out) == 0);
  REQUIRE(sh(fmt::format("{e} --batch 1 --shard 0/3 -o {d}/e0.bipo && {e} --shard 1/3 -o {d}/e1.bipo && "
                         "{e} --shard 2/3 --batch 2 -o {d}/e2.bipo && cat {d}/e0.bipo {d}/e1.bipo {d}/e2.bipo > {d}/e.bipo",
                         fmt::arg("e", edit), fmt::arg("d", dir.path)),
             &out) == 0);
  CHECK(stream_bytes(dir / "e_all.bipo") == stream_bytes(dir / "e.bipo"));

  // Tokenizing: shards of a stream file.
  const std::string tokz = fmt::format("{} {} -m {} --threads 1", bin("motion-tokenize"), dir / "feats.bipo",
                                       dir / "tokenizer.tok");
  REQUIRE(sh(fmt::format("{t} -o {d}/t_all.bipo && {t} --shard 0/2 -o {d}/t0.bipo && {t} --shard 1/2 -o {d}/t1.bipo "
                         "&& cat {d}/t0.bipo {d}/t1.bipo > {d}/t.bipo",
                         fmt::arg("t", tokz), fmt::arg("d", dir.path)),
             &out) == 0);
  CHECK(stream_bytes(dir / "t_all.bipo") == stream_bytes(dir / "t.bipo"));
  // stdin cannot be split; a bad spec is named.
  sh(fmt::format("cat {} | {} - -m {} --shard 0/2 > /dev/null", dir / "feats.bipo", bin("motion-tokenize"),
                 dir / "tokenizer.tok"), &out);
  CHECK_THAT(out, Catch::Contains("a stream on stdin cannot be split"));
  sh(fmt::format("{} --shard 2/2 -o {}", tokz, dir / "x.bipo"), &out);
  CHECK_THAT(out, Catch::Contains("--shard 2/2: expected 0 <= I < N"));

  // Rendering, one file a record: the shards' files are the single process's files.
  if (fs::exists(bin("motion-render"))) {
    fs::create_directories(dir / "r1"), fs::create_directories(dir / "r2");
    const std::string render = fmt::format("{} {} --size 96x96 --frames 2", bin("motion-render"), dir / "feats.bipo");
    const int rc = sh(fmt::format("{r} -o {d}/r1/{{index}}_{{name}}.png && {r} -o {d}/r2/{{index}}_{{name}}.png --shard 0/2 && "
                           "RANK=1 WORLD_SIZE=2 {r} -o {d}/r2/{{index}}_{{name}}.png",
                           fmt::arg("r", render), fmt::arg("d", dir.path)),
               &out);
    INFO(out);
    REQUIRE(rc == 0);
    std::vector<std::string> one, two;
    for (const auto& e : fs::directory_iterator(dir / "r1")) one.push_back(e.path().filename());
    for (const auto& e : fs::directory_iterator(dir / "r2")) two.push_back(e.path().filename());
    std::sort(one.begin(), one.end()), std::sort(two.begin(), two.end());
    CHECK(one.size() == 10);  // 5 prompts x 2 samples
    REQUIRE(one == two);
    for (const auto& f : one) {
      std::ifstream a(dir / ("r1/" + f), std::ios::binary), b(dir / ("r2/" + f), std::ios::binary);
      CHECK(std::string(std::istreambuf_iterator<char>(a), {}) == std::string(std::istreambuf_iterator<char>(b), {}));
    }
    sh(fmt::format("{} -o {} --shard 0/2", render, dir / "grid.png"), &out);
    CHECK_THAT(out, Catch::Contains("needs one file a record: put {name} or {index} in -o"));
  }
}

TEST_CASE("motion-train-bipo under torchrun (when installed) is the same training as 1 rank", "[dist]") {
  if (!fs::exists(bin("motion-train-bipo"))) bipo_test::skip("motion-train-bipo is not built");
  if (std::system("command -v torchrun > /dev/null 2>&1") != 0) bipo_test::skip("torchrun is not installed");
  const bipo_test::ScopedTempDir dir("dist_test_torchrun");
  write_tokens(dir / "train.bipo", 10, 1);
  const std::string common = fmt::format(
      "{} {} --cache-dir {} --embed-dim 8 --layers 1 --heads 2 --dropout 0 --batch 4 --iters 3 --save-every 3 "
      "--seed 5 --threads 1 --log-level warn --dist-timeout 30",
      bin("motion-train-bipo"), dir / "train.bipo", dir / "cache");
  std::string out;
  REQUIRE(sh(fmt::format("OMP_NUM_THREADS=1 {} -o {}", common, dir / "one.safetensors"), &out) == 0);
  // Debian's torch 1.13 torchrun needs --redirects/--tee on Python 3.11 (docs/distributed.md).
  const int rc = sh(fmt::format("torchrun --redirects 2 --tee 2 --nnodes 1 --nproc_per_node 2 --rdzv_backend c10d "
                                "--rdzv_endpoint 127.0.0.1:{} --no_python {} -o {}",
                                port_for(10), common, dir / "two.safetensors"),
                    &out);
  INFO(out);
  REQUIRE(rc == 0);
  CHECK(max_abs_diff(dir / "one.safetensors", dir / "two.safetensors") < 1e-5);
}

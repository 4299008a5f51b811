#include "bipo/dist.h"

// ProcessGroupGloo.hpp is empty unless this is set (Debian's LibTorch is built with Gloo).
#define USE_C10D_GLOO 1

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>

#include <cstdlib>
#include <thread>

#include "bipo/error.h"
#include "motion/stream/record_source.h"

namespace bipo {
namespace {

const char* env_var(const char* name) {
  const char* v = std::getenv(name);
  return v && *v ? v : nullptr;
}

int env_int(const char* name, int lo, int hi) {
  const char* v = env_var(name);
  try {
    size_t used = 0;
    const int x = std::stoi(v, &used);
    if (used == std::string(v).size() && x >= lo && x <= hi) return x;
  } catch (const std::exception&) {
  }
  throw Error(fmt::format("${}: expected a whole number in [{}, {}], got '{}'", name, lo, hi, v));
}

bool is_loopback(const std::string& host) { return host == "localhost" || host.rfind("127.", 0) == 0; }

std::vector<uint8_t> to_bytes(const std::string& s) { return {s.begin(), s.end()}; }

}  // namespace

DistEnv detect_dist_env(const std::string& dist_url) {
  DistEnv e;
  const bool torchrun = env_var("RANK") && env_var("WORLD_SIZE");
  const bool slurm = !torchrun && env_var("SLURM_PROCID") && env_var("SLURM_NTASKS");
  if (!torchrun && !slurm) return e;
  e.source = torchrun ? "torchrun" : "slurm";
  e.world_size = env_int(torchrun ? "WORLD_SIZE" : "SLURM_NTASKS", 1, 1 << 20);
  e.rank = env_int(torchrun ? "RANK" : "SLURM_PROCID", 0, e.world_size - 1);
  const char* local = torchrun ? "LOCAL_RANK" : "SLURM_LOCALID";
  e.local_rank = env_var(local) ? env_int(local, 0, 1 << 20) : 0;
  if (env_var("MASTER_ADDR")) e.master_addr = env_var("MASTER_ADDR");
  if (env_var("MASTER_PORT")) e.master_port = env_int("MASTER_PORT", 1, 65535);
  if (!dist_url.empty()) {
    // tcp://HOST:PORT overrides the variables.
    const std::string p = "tcp://";
    const auto colon = dist_url.rfind(':');
    if (dist_url.rfind(p, 0) != 0 || colon == std::string::npos || colon <= p.size())
      throw Error(fmt::format("--dist-url: expected tcp://HOST:PORT, got '{}'", dist_url));
    e.master_addr = dist_url.substr(p.size(), colon - p.size());
    try {
      size_t used = 0;
      e.master_port = std::stoi(dist_url.substr(colon + 1), &used);
      if (used != dist_url.size() - colon - 1 || e.master_port < 1 || e.master_port > 65535) throw Error("port");
    } catch (const std::exception&) {
      throw Error(fmt::format("--dist-url: bad port in '{}'", dist_url));
    }
  }
  if (e.distributed() && (e.master_addr.empty() || e.master_port == 0))
    throw Error(fmt::format("a {}-rank job ({}) needs the rendezvous address: set MASTER_ADDR and MASTER_PORT, or "
                            "give --dist-url tcp://HOST:PORT", e.world_size, e.source));
  return e;
}

std::pair<int64_t, int64_t> rank_slice(int64_t n, int rank, int world) { return motion::shard_range(n, rank, world); }

struct DistGroup::Impl {
  c10::intrusive_ptr<c10d::TCPStore> store;
  c10::intrusive_ptr<c10d::ProcessGroupGloo> pg;
};

DistGroup::DistGroup(const DistEnv& e, std::chrono::milliseconds timeout, const std::string& backend)
    : env_(e), timeout_(timeout), impl_(std::make_unique<Impl>()) {
  if (backend == "nccl")
    throw Error("--device cuda: this LibTorch has no NCCL (ProcessGroupNCCL); distributed training runs on CPU "
                "tensors with Gloo");
  if (backend != "gloo") throw Error(fmt::format("unknown distributed backend '{}' (expected gloo)", backend));
  const std::string where = fmt::format("{}:{}", e.master_addr, e.master_port);
  try {
    c10d::TCPStoreOptions so;
    so.port = static_cast<uint16_t>(e.master_port);
    so.isServer = e.rank == 0;
    so.numWorkers = static_cast<size_t>(e.world_size);
    so.waitWorkers = true;
    so.timeout = timeout;
    impl_->store = c10::make_intrusive<c10d::TCPStore>(e.master_addr, so);
  } catch (const std::exception& ex) {
    const std::string msg = ex.what();
    if (e.rank == 0)
      throw Error(fmt::format("rank 0 cannot serve the rendezvous on {} (is the port busy?): {}", where,
                              msg.substr(0, msg.find('\n'))));
    throw Error(fmt::format("rank {} cannot reach the rendezvous on {} within {} s: {}", e.rank, where,
                            timeout.count() / 1000.0, msg.substr(0, msg.find('\n'))));
  }
  try {
    auto opts = c10d::ProcessGroupGloo::Options::create(timeout);
    if (const char* ifname = env_var("GLOO_SOCKET_IFNAME"))
      opts->devices.push_back(c10d::ProcessGroupGloo::createDeviceForInterface(ifname));
    else if (is_loopback(e.master_addr))
      opts->devices.push_back(c10d::ProcessGroupGloo::createDeviceForHostname("127.0.0.1"));
    else
      opts->devices.push_back(c10d::ProcessGroupGloo::createDefaultDevice());
    opts->threads = 2;
    impl_->pg = c10::make_intrusive<c10d::ProcessGroupGloo>(impl_->store, e.rank, e.world_size, opts);
  } catch (const std::exception& ex) {
    fail("joining the Gloo group", ex);
  }
}

DistGroup::~DistGroup() = default;

void DistGroup::fail(const std::string& what, const std::exception& e) {
  // Tell the others this rank is alive and failing, then name the ranks that said nothing.
  std::string lost;
  try {
    impl_->store->setTimeout(std::chrono::milliseconds(2000));
    impl_->store->set(fmt::format("failed/{}", env_.rank), to_bytes("1"));
    std::this_thread::sleep_for(std::chrono::milliseconds(1000));
    std::vector<std::string> silent;
    for (int r = 0; r < env_.world_size; ++r) {
      if (r == env_.rank || impl_->store->check({fmt::format("failed/{}", r)})) continue;
      std::string step = "?";
      const auto hb = fmt::format("step/{}", r);
      if (impl_->store->check({hb})) {
        const auto v = impl_->store->get(hb);
        step = std::string(v.begin(), v.end());
      }
      silent.push_back(fmt::format("rank {} (last at step {})", r, step));
    }
    if (!silent.empty()) lost = fmt::format("lost {}", fmt::join(silent, ", "));
  } catch (const std::exception&) {
    lost = env_.rank == 0 ? "the rendezvous store is gone" : "lost rank 0 (the rendezvous host)";
  }
  std::string msg = e.what();
  msg = msg.substr(0, msg.find('\n'));
  throw Error(fmt::format("rank {} of {}: {} failed{}: {}", env_.rank, env_.world_size, what,
                          lost.empty() ? "" : " (" + lost + ")", msg));
}

void DistGroup::broadcast(std::vector<torch::Tensor> tensors, int root) {
  try {
    c10d::BroadcastOptions o;
    o.rootRank = root;
    o.timeout = timeout_;
    for (auto& t : tensors) {
      std::vector<torch::Tensor> one = {t};
      impl_->pg->broadcast(one, o)->wait();
    }
  } catch (const std::exception& e) {
    fail("broadcast", e);
  }
}

void DistGroup::all_reduce_sum(std::vector<torch::Tensor> tensors, const std::string& what) {
  constexpr int64_t kBucketBytes = 25 << 20;
  try {
    c10d::AllreduceOptions o;
    o.reduceOp = c10d::ReduceOp::SUM;
    o.timeout = timeout_;
    for (size_t i = 0; i < tensors.size();) {
      // One bucket: consecutive tensors of one dtype up to kBucketBytes, flattened together.
      std::vector<torch::Tensor> bucket;
      int64_t bytes = 0;
      const auto dtype = tensors[i].scalar_type();
      while (i < tensors.size() && tensors[i].scalar_type() == dtype &&
             (bucket.empty() || bytes + tensors[i].nbytes() <= kBucketBytes)) {
        bytes += tensors[i].nbytes();
        bucket.push_back(tensors[i++]);
      }
      std::vector<torch::Tensor> flat;
      for (auto& t : bucket) flat.push_back(t.reshape({-1}));
      std::vector<torch::Tensor> buf = {torch::cat(flat)};
      impl_->pg->allreduce(buf, o)->wait();
      int64_t off = 0;
      for (auto& t : bucket) {
        t.copy_(buf[0].narrow(0, off, t.numel()).view_as(t));
        off += t.numel();
      }
    }
  } catch (const std::exception& e) {
    fail(what, e);
  }
}

torch::Tensor DistGroup::all_gather_cat(const torch::Tensor& t) {
  try {
    std::vector<torch::Tensor> in = {t.contiguous()};
    std::vector<std::vector<torch::Tensor>> out(1);
    for (int r = 0; r < env_.world_size; ++r) out[0].push_back(torch::empty_like(in[0]));
    impl_->pg->allgather(out, in)->wait();
    return torch::cat(out[0], 0);
  } catch (const std::exception& e) {
    fail("all-gather", e);
  }
}

std::vector<std::string> DistGroup::all_gather_strings(const std::string& s, const std::string& key) {
  const std::string k = fmt::format("gather/{}/{}", key, n_gathers_++);
  try {
    impl_->store->set(fmt::format("{}/{}", k, env_.rank), to_bytes(s));
    std::vector<std::string> out;
    for (int r = 0; r < env_.world_size; ++r) {
      const auto v = impl_->store->get(fmt::format("{}/{}", k, r));
      out.emplace_back(v.begin(), v.end());
    }
    return out;
  } catch (const std::exception& e) {
    fail("exchanging " + key, e);
  }
}

void DistGroup::barrier(const std::string& what) {
  try {
    // A one-element all-reduce: Gloo's barrier, with the group's timeout.
    std::vector<torch::Tensor> t = {torch::zeros({1})};
    impl_->pg->allreduce(t)->wait();
  } catch (const std::exception& e) {
    fail(what, e);
  }
}

void DistGroup::heartbeat(int64_t step) {
  try {
    impl_->store->set(fmt::format("step/{}", env_.rank), to_bytes(std::to_string(step)));
  } catch (const std::exception& e) {
    fail("heartbeat", e);
  }
}

torch::Tensor all_gather_rows(DistGroup& group, const torch::Tensor& local, int64_t n) {
  const int world = group.world_size(), me = group.rank();
  const auto [b0, b1] = rank_slice(n, me, world);
  if (local.dim() < 1 || local.size(0) != b1 - b0)
    throw Error(fmt::format("all_gather_rows: rank {} holds {} rows, its slice of {} is {}", me,
                            local.dim() ? local.size(0) : 0, n, b1 - b0));
  // Gloo gathers equal shapes: each rank pads its slice to the largest one.
  const int64_t cap = (n + world - 1) / world;
  auto shape = local.sizes().vec();
  shape[0] = cap;
  auto padded = torch::zeros(shape, local.options().requires_grad(false));
  if (b1 > b0) padded.narrow(0, 0, b1 - b0).copy_(local.detach());
  const auto all = group.all_gather_cat(padded);
  std::vector<torch::Tensor> parts;
  for (int r = 0; r < world; ++r) {
    const auto [c0, c1] = rank_slice(n, r, world);
    if (c1 == c0) continue;
    parts.push_back(r == me ? local : all.narrow(0, r * cap, c1 - c0));
  }
  return torch::cat(parts, 0);
}

void all_reduce_gradients(DistGroup& group, const std::vector<torch::Tensor>& params, double share,
                          std::vector<double>& stats, const std::string& what) {
  torch::NoGradGuard ng;
  std::vector<torch::Tensor> bufs;
  for (auto p : params) {
    if (!p.grad().defined()) p.mutable_grad() = torch::zeros_like(p);
    if (share != 1.0) p.mutable_grad().mul_(share);
    bufs.push_back(p.mutable_grad());
  }
  auto s = torch::tensor(stats, torch::kDouble) * share;
  bufs.push_back(s);
  group.all_reduce_sum(bufs, what);
  for (size_t i = 0; i < stats.size(); ++i) stats[i] = s[static_cast<int64_t>(i)].item<double>();
}

void check_same_config(DistGroup& group, const std::string& fingerprint_json, const std::string& key) {
  const auto all = group.all_gather_strings(fingerprint_json, key);
  const auto ref = nlohmann::json::parse(all[0]);
  for (size_t r = 1; r < all.size(); ++r) {
    if (all[r] == all[0]) continue;
    const auto other = nlohmann::json::parse(all[r]);
    std::string field = "?";
    for (auto it = ref.begin(); it != ref.end(); ++it)
      if (!other.contains(it.key()) || other.at(it.key()) != it.value()) {
        field = fmt::format("'{}': {} on rank 0, {} on rank {}", it.key(), it.value().dump(),
                            other.contains(it.key()) ? other.at(it.key()).dump() : "nothing", r);
        break;
      }
    group.barrier("reporting a config mismatch");  // every rank reads the strings before rank 0 exits
    throw Error(fmt::format("rank {} was started with other flags or data than rank 0: {}", r, field));
  }
}

}  // namespace bipo

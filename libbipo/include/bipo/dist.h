// Data-parallel training across processes and machines on LibTorch's c10d: a c10d::TCPStore
// rendezvous and a ProcessGroupGloo (CPU tensors). The launcher (torchrun, srun, or a shell that
// sets the variables) starts one process per rank; docs/distributed.md gives the commands.
//
// Every collective here throws bipo::Error when another rank is lost or does not answer within
// the timeout; the message names the lost rank when the rendezvous store can tell.
#pragma once

#include <torch/torch.h>

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace bipo {

// Where a process stands in a distributed job.
struct DistEnv {
  int rank = 0, world_size = 1, local_rank = 0;
  std::string master_addr;  // the rendezvous host (rank 0 listens there)
  int master_port = 0;
  std::string source;  // "torchrun", "slurm" or "" (a single process)
  bool distributed() const { return world_size > 1; }
};

// RANK, WORLD_SIZE, LOCAL_RANK, MASTER_ADDR and MASTER_PORT (torchrun's variables); else
// SLURM_PROCID, SLURM_NTASKS and SLURM_LOCALID with the address from `dist_url`
// ("tcp://HOST:PORT") or MASTER_ADDR/MASTER_PORT. Without either, a single process (rank 0 of 1),
// also when dist_url is given. Throws bipo::Error naming the variable on a bad value, a rank
// outside [0, world), or a multi-rank job without an address.
DistEnv detect_dist_env(const std::string& dist_url = "");

class DistGroup {
 public:
  // Joins the job: rank 0 serves the TCPStore on master_port, the others connect to it; then a
  // Gloo group over TCP. `timeout` bounds the rendezvous and every collective. backend: "gloo"
  // (CPU); "nccl" throws bipo::Error unless this LibTorch was built with it (Debian's is not).
  // A busy port or an unreachable host throws bipo::Error naming HOST:PORT.
  DistGroup(const DistEnv& env, std::chrono::milliseconds timeout, const std::string& backend = "gloo");
  ~DistGroup();
  DistGroup(const DistGroup&) = delete;
  DistGroup& operator=(const DistGroup&) = delete;

  int rank() const { return env_.rank; }
  int world_size() const { return env_.world_size; }
  const DistEnv& env() const { return env_; }

  // Copies rank `root`'s tensors into every rank's (in place, same shapes on every rank).
  void broadcast(std::vector<torch::Tensor> tensors, int root = 0);
  // Sums in place over the ranks. Small tensors are packed into ~25 MB buckets (one collective
  // per bucket). `what` names the operation in errors.
  void all_reduce_sum(std::vector<torch::Tensor> tensors, const std::string& what = "all-reduce");
  // Every rank's `t` (the same shape everywhere) concatenated along dim 0 in rank order.
  torch::Tensor all_gather_cat(const torch::Tensor& t);
  // Every rank's string, in rank order (through the store).
  std::vector<std::string> all_gather_strings(const std::string& s, const std::string& key);
  void barrier(const std::string& what = "barrier");

  // The training step this rank has reached; a lost rank is reported with its last step.
  void heartbeat(int64_t step);

 private:
  struct Impl;
  [[noreturn]] void fail(const std::string& what, const std::exception& e);
  DistEnv env_;
  std::chrono::milliseconds timeout_;
  std::unique_ptr<Impl> impl_;
  int64_t n_gathers_ = 0;
};

// Rank `rank` of `world`'s part of a global batch of n: the half-open range [begin, end), the
// ranks in order, the first n % world ranks one larger.
std::pair<int64_t, int64_t> rank_slice(int64_t n, int rank, int world);

// The whole [n, ...] global batch, in row order, from every rank's slice: this rank holds rows
// rank_slice(n, rank, world) as `local` (the same trailing shape on every rank; a slice may be
// empty). The local rows stay connected to autograd and the others are constants, so when every
// rank computes the same loss on the gathered rows, the sum of the ranks' gradients is the
// gradient of that loss (the contrastive trainers' in-batch negatives).
torch::Tensor all_gather_rows(DistGroup& group, const torch::Tensor& local, int64_t n);

// Sums every rank's gradients of `params` (an undefined gradient counts as zeros and is
// allocated), each first multiplied by `share`, and `stats` (likewise weighted), in one bucketed
// all-reduce. share = local rows / global rows turns per-rank batch means into the global mean;
// share = 1 fits a loss that every rank computes on the whole gathered batch.
void all_reduce_gradients(DistGroup& group, const std::vector<torch::Tensor>& params, double share,
                          std::vector<double>& stats, const std::string& what);

// Stops every rank unless all of them hold the same `fingerprint` (a JSON object of the resolved
// flags, model and data hash): bipo::Error naming the first differing rank and key, as in
// "rank 1 was started with other flags or data than rank 0: 'lr': 0.0001 on rank 0, 0.5 on rank 1".
void check_same_config(DistGroup& group, const std::string& fingerprint_json, const std::string& key = "config");

}  // namespace bipo

#include "bipo/threads.h"

#include <ATen/Parallel.h>
#include <c10/core/GradMode.h>
#include <c10/core/InferenceMode.h>
#include <fmt/format.h>
#include <sched.h>

#include <atomic>
#include <condition_variable>
#include <cstdlib>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

#include "bipo/error.h"
#include "blas_symbol.h"

namespace bipo {

namespace {

using SetThreads = void (*)(int);
using GetThreads = int (*)();

// OpenBLAS's own thread-count functions (only OpenBLAS has them).
SetThreads openblas_set() {
  static const auto f = blas_symbol<SetThreads>("openblas_set_num_threads");
  return f;
}
GetThreads openblas_get() {
  static const auto f = blas_symbol<GetThreads>("openblas_get_num_threads");
  return f;
}

int env_threads(const char* name) {
  const char* v = std::getenv(name);
  if (!v || !*v) return 0;
  char* end = nullptr;
  const long n = std::strtol(v, &end, 10);
  return (end && *end == '\0' && n > 0 && n < 1024) ? static_cast<int>(n) : 0;
}

int default_threads() {
  for (const char* name : {"BIPO_THREADS", "OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"})
    if (int n = env_threads(name)) return std::min(n, 6);
  cpu_set_t set;
  int cpus = 0;
  if (sched_getaffinity(0, sizeof(set), &set) == 0) cpus = CPU_COUNT(&set);
  if (cpus <= 0) cpus = static_cast<int>(std::thread::hardware_concurrency());
  return std::max(1, std::min(cpus, 6));
}

// A fixed set of workers that sleep between jobs. One job at a time (parallel_parts is not
// reentrant); the caller takes tasks too.
class Pool {
 public:
  explicit Pool(int threads) { resize(threads); }
  ~Pool() { stop_workers(); }

  int threads() const { return static_cast<int>(workers_.size()) + 1; }

  void resize(int threads) {
    stop_workers();
    stop_ = false;
    for (int i = 1; i < threads; ++i) workers_.emplace_back([this] { work(); });
  }

  void run(int n, const std::function<void(int)>& f) {
    if (workers_.empty() || n <= 1) {
      for (int i = 0; i < n; ++i) f(i);
      return;
    }
    {
      std::lock_guard<std::mutex> lk(m_);
      task_ = &f;
      n_ = n;
      next_.store(0);
      busy_ = static_cast<int>(workers_.size());
      grad_ = c10::GradMode::is_enabled();
      inference_ = c10::InferenceMode::is_enabled();
      error_ = nullptr;
      ++generation_;
    }
    start_.notify_all();
    take_tasks();
    std::unique_lock<std::mutex> lk(m_);
    done_.wait(lk, [this] { return busy_ == 0; });
    task_ = nullptr;
    if (error_) std::rethrow_exception(error_);
  }

 private:
  void take_tasks() {
    for (int i = next_.fetch_add(1); i < n_; i = next_.fetch_add(1)) {
      try {
        (*task_)(i);
      } catch (...) {
        std::lock_guard<std::mutex> lk(m_);
        if (!error_) error_ = std::current_exception();
      }
    }
  }

  void work() {
    // One intra-op thread in the workers: the pool is the parallelism (torch's own pool would
    // oversubscribe the cores).
    at::internal::lazy_init_num_threads();
    using OmpSet = void (*)(int);
    if (auto omp_set = reinterpret_cast<OmpSet>(dlsym(RTLD_DEFAULT, "omp_set_num_threads"))) omp_set(1);
    uint64_t seen = 0;
    for (;;) {
      bool grad = false, inference = false;
      {
        std::unique_lock<std::mutex> lk(m_);
        start_.wait(lk, [&] { return stop_ || generation_ != seen; });
        if (stop_) return;
        seen = generation_;
        grad = grad_;
        inference = inference_;
      }
      {
        c10::AutoGradMode g(grad);
        if (inference) {
          c10::InferenceMode im;
          take_tasks();
        } else {
          take_tasks();
        }
      }
      std::lock_guard<std::mutex> lk(m_);
      if (--busy_ == 0) done_.notify_one();
    }
  }

  void stop_workers() {
    {
      std::lock_guard<std::mutex> lk(m_);
      stop_ = true;
    }
    start_.notify_all();
    for (auto& t : workers_) t.join();
    workers_.clear();
  }

  std::vector<std::thread> workers_;
  std::mutex m_;
  std::condition_variable start_, done_;
  const std::function<void(int)>* task_ = nullptr;
  int n_ = 0;
  std::atomic<int> next_{0};
  int busy_ = 0;
  bool grad_ = false, inference_ = false, stop_ = false;
  uint64_t generation_ = 0;
  std::exception_ptr error_;
};

std::mutex pool_mutex;

Pool& pool() {
  static Pool p(default_threads());
  return p;
}

}  // namespace

int part_threads() {
  std::lock_guard<std::mutex> lk(pool_mutex);
  return pool().threads();
}

void set_part_threads(int n) {
  if (n < 1 || n > 64) throw Error(fmt::format("threads: the part pool needs 1 to 64 threads, got {}", n));
  std::lock_guard<std::mutex> lk(pool_mutex);
  if (pool().threads() != n) pool().resize(n);
}

int blas_threads() { return openblas_get() ? openblas_get()() : 0; }

void set_blas_threads(int n) {
  if (openblas_set() && n > 0) openblas_set()(n);
}

void parallel_parts(int n, const std::function<void(int)>& f) {
  std::lock_guard<std::mutex> lk(pool_mutex);
  const int before = blas_threads();
  if (before > 1) set_blas_threads(1);
  try {
    pool().run(n, f);
  } catch (...) {
    if (before > 1) set_blas_threads(before);
    throw;
  }
  if (before > 1) set_blas_threads(before);
}

}  // namespace bipo

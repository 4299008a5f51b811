// Threads of inference. The six part streams of a BiPO transformer layer are independent once
// the layer's fuse inputs are known, so an inference forward (no autograd) runs them on a small
// pool of worker threads, each part's matmuls on one BLAS thread. At batch 1 this beats one
// multi-threaded BLAS call per matmul: the matrices are small (rows = 1 in an AR step, 52 in a
// refinement pass), and splitting each of them costs more than it gains.
//
// Results do not depend on the number of threads: every part's operations are the same
// single-threaded calls whichever thread runs them (tests/bipo/threads_test.cpp).
#pragma once

#include <functional>

namespace bipo {

// Worker threads of the part pool, the calling thread included. The default, read once: the
// environment's BIPO_THREADS, else OPENBLAS_NUM_THREADS, else OMP_NUM_THREADS, else the CPUs
// this process may run on; capped at 6 (one per part).
int part_threads();
// Sets the pool size (1 = the caller runs every part alone). Throws bipo::Error outside [1, 64].
void set_part_threads(int n);

// Runs f(0) ... f(n - 1), spread over the pool, and returns when all are done; with one thread
// they run in order on the caller. The first exception thrown by a task is rethrown here, after
// the others finish. Each task runs with the caller's autograd mode. While tasks run, OpenBLAS
// is told to use one thread (restored afterwards), also when the pool has one thread, so that
// the results are the same for every pool size. Not reentrant: a task must not call it.
void parallel_parts(int n, const std::function<void(int)>& f);

// OpenBLAS's thread count, through its own API when the process has OpenBLAS (else 0 / no-op).
int blas_threads();
void set_blas_threads(int n);

// Sets OpenBLAS to n threads for a scope and restores the count after. The tokenizer's encode
// and decode run on one BLAS thread: OpenBLAS splits its convolutions' GEMMs by the thread
// count, and the decoded features' bytes changed with it (tests/apps/determinism.cmake).
class ScopedBlasThreads {
 public:
  explicit ScopedBlasThreads(int n) : before_(blas_threads()) {
    if (before_ > 0 && before_ != n) set_blas_threads(n);
  }
  ~ScopedBlasThreads() {
    if (before_ > 0 && blas_threads() != before_) set_blas_threads(before_);
  }
  ScopedBlasThreads(const ScopedBlasThreads&) = delete;
  ScopedBlasThreads& operator=(const ScopedBlasThreads&) = delete;

 private:
  int before_;
};

}  // namespace bipo

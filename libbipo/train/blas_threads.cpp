#include "bipo_train/blas_threads.h"

#include <dlfcn.h>

namespace bipo_train {

bool pin_blas_threads(int n) {
  if (n < 1) n = 1;
  // Looked up, not linked: LibTorch's BLAS is whatever the distribution's libblas.so.3 points to.
  using SetThreads = void (*)(int);
  for (const char* name : {"openblas_set_num_threads", "MKL_Set_Num_Threads"}) {
    if (auto* f = reinterpret_cast<SetThreads>(dlsym(RTLD_DEFAULT, name))) {
      f(n);
      return true;
    }
  }
  return false;
}

}  // namespace bipo_train

// A function of the BLAS that libtorch links, resolved at run time: the BLAS behind libtorch is
// whichever libblas.so.3 the system selects (OpenBLAS here), and some functions only OpenBLAS
// has. Null where the process has no such symbol.
#pragma once

#include <dlfcn.h>

namespace bipo {

template <typename F>
F blas_symbol(const char* name) {
  return reinterpret_cast<F>(dlsym(RTLD_DEFAULT, name));
}

}  // namespace bipo

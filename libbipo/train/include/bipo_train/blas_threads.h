// The BLAS thread pool of the trainers (docs/apps.md "Determinism").
//
// OpenBLAS splits some products (the weight gradients among them) differently with another
// thread count, so that weights trained with OPENBLAS_NUM_THREADS=1 and =2 differ in the last bits,
// and torchrun's OMP_NUM_THREADS=1 changes them too. The trainers pin the pool to their torch
// thread count (--threads), so that the same seed, input and --threads give the same bytes
// whatever the environment says.
#pragma once

namespace bipo_train {

// Sets the BLAS library's thread count to n (n >= 1), found at run time: OpenBLAS
// (openblas_set_num_threads) or MKL (MKL_Set_Num_Threads). Returns false, changing nothing,
// when the process has neither (a BLAS without a thread pool).
bool pin_blas_threads(int n);

}  // namespace bipo_train

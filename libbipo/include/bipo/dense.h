// The dense layer of inference on raw buffers: y = x W^T + bias, with W in torch's Linear
// layout (row-major [out, in]). It is the matrix product of every Linear layer of the raw
// transformer paths (transformer_step.cpp): an AR step has 1 row per sequence, a refinement
// pass 52 (block size 51 + 1) per sequence, so the products are short and wide.
//
// The AVX2 kernel here reads the weights in place: each output is a dot product of an input
// row and a weight row, computed 8 lanes at a time with FMA over a tile of up to 3 rows by 4
// outputs (12 accumulators), and reduced in one fixed order at the end. OpenBLAS, which
// libtorch links, packs the weight matrix at every GEMM call instead and runs an outer-product
// kernel, which pays off once there are enough rows to reuse the packed panels. Measured on
// this project's machine (2026-12-18, AMD EPYC, 2 cores, the paper model; docs/performance.md):
// - at batch 1 (AR steps of 1 row, refinement passes of 52) the AVX2 kernel made the AR phase
//   1.1-1.2x and the refinement 1.07-1.08x faster than OpenBLAS, alone or with OpenBLAS for the
//   in = 256 layers (where the kernel's per-tile reduction weighs most);
// - at batch 32 (passes of 1,664 rows) OpenBLAS ran the refinement 1.05x faster.
// So dense_forward ("auto") uses the AVX2 kernel below kDenseBlasMinRows rows and OpenBLAS from
// there on.
//
// **dense_avx2 computes every output element the same way whatever the number of rows or its
// place in the tile**: lane j sums k = j, j + 8, ... in order, the last partial block is
// masked, and the 8 lanes are added in a fixed tree. So with it a row's result does not depend
// on the batch it is in or on the thread that runs it (tests/bipo/dense_test.cpp). The results
// differ from OpenBLAS's within float rounding. In "auto" this holds up to kDenseBlasMinRows
// rows (a refinement pass of up to 9 sequences); a larger batch goes to OpenBLAS, whose last
// bits can differ (the sampled tokens, compared by tests/apps/determinism.cmake, do not in
// practice). The same shape, input and thread count always give the same bytes.
//
// BIPO_DENSE=avx2 or BIPO_DENSE=blas in the environment (read once) forces one of them, for
// benchmarks; without AVX2 and FMA (checked at run time) everything goes to the BLAS sgemm /
// sgemv that libtorch links.
#pragma once

namespace bipo {

// y[r * out + o] = bias[o] + sum_k x[r * in + k] * w[o * in + k], for r < rows and o < out.
// bias may be null (then 0). x and y must not overlap. Allocates nothing.
void dense_forward(const float* w, const float* bias, const float* x, float* y, int rows, int in, int out);

// Which implementation dense_forward uses in this process: "auto", "avx2" or "blas".
const char* dense_backend();

// The "auto" rule: dense_forward sends products of fewer rows than this to dense_avx2.
constexpr int kDenseBlasMinRows = 512;

// The two implementations, for tests and benchmarks. dense_blas needs the BLAS that libtorch
// links (throws bipo::Error without it); dense_avx2 needs AVX2 + FMA (throws without them).
void dense_avx2(const float* w, const float* bias, const float* x, float* y, int rows, int in, int out);
void dense_blas(const float* w, const float* bias, const float* x, float* y, int rows, int in, int out);
bool dense_avx2_supported();
bool dense_blas_available();

// The Fortran BLAS sgemm_ that libtorch links (OpenBLAS here), resolved at run time; null where
// the process has none. The raw paths' attention calls it directly.
using BlasSgemm = void (*)(const char* transa, const char* transb, const int* m, const int* n, const int* k,
                           const float* alpha, const float* a, const int* lda, const float* b, const int* ldb,
                           const float* beta, float* c, const int* ldc);
BlasSgemm blas_sgemm();

}  // namespace bipo

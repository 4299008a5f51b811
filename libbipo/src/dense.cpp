// The dense layer of the raw inference paths: an AVX2 + FMA kernel that reads the weights in
// place, and the BLAS fallback. See bipo/dense.h for the summation order and what it gives.
#include "bipo/dense.h"

#include <immintrin.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <string>

#include "bipo/error.h"
#include "blas_symbol.h"

namespace bipo {

namespace {

using Sgemv = void (*)(const char*, const int*, const int*, const float*, const float*, const int*, const float*,
                       const int*, const float*, float*, const int*);

Sgemv blas_sgemv() {
  static const auto f = blas_symbol<Sgemv>("sgemv_");
  return f;
}

#define BIPO_AVX2 __attribute__((target("avx2,fma")))

// Lanes below n (0 <= n < 8) set.
BIPO_AVX2 inline __m256i lanes_below(int n) {
  return _mm256_cmpgt_epi32(_mm256_set1_epi32(n), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
}

// [sum of a's 8 lanes, b's, c's, d's]. Each sum is ((l0 + l1) + (l2 + l3)) + ((l4 + l5) + (l6 + l7))
// of its own vector alone, so a zero vector in a slot changes nothing in the others.
BIPO_AVX2 inline __m128 reduce4(__m256 a, __m256 b, __m256 c, __m256 d) {
  const __m256 ab = _mm256_hadd_ps(a, b);     // a01 a23 b01 b23 | a45 a67 b45 b67
  const __m256 cd = _mm256_hadd_ps(c, d);     // c01 c23 d01 d23 | c45 c67 d45 d67
  const __m256 abcd = _mm256_hadd_ps(ab, cd);  // a0-3 b0-3 c0-3 d0-3 | a4-7 b4-7 c4-7 d4-7
  return _mm_add_ps(_mm256_castps256_ps128(abcd), _mm256_extractf128_ps(abcd, 1));
}

// y[m * out + n] = bias[n] + dot(x[m * in ...], w[n * in ...]) for m < MR, n < NR. The first kfull
// (a multiple of 8) columns in full vectors, then the `tail` last ones under a mask.
template <int MR, int NR>
BIPO_AVX2 void tile(const float* x, const float* w, const float* bias, float* y, int in, int out, int kfull,
                    int tail) {
  static_assert(MR >= 1 && NR >= 1 && MR * NR <= 12 && MR + MR * NR <= 15, "the tile must fit the 16 registers");
  __m256 acc[MR][NR];
  for (int m = 0; m < MR; ++m)
    for (int n = 0; n < NR; ++n) acc[m][n] = _mm256_setzero_ps();
  for (int k = 0; k < kfull; k += 8) {
    __m256 xv[MR];
    for (int m = 0; m < MR; ++m) xv[m] = _mm256_loadu_ps(x + static_cast<size_t>(m) * in + k);
    for (int n = 0; n < NR; ++n) {
      const __m256 wv = _mm256_loadu_ps(w + static_cast<size_t>(n) * in + k);
      for (int m = 0; m < MR; ++m) acc[m][n] = _mm256_fmadd_ps(xv[m], wv, acc[m][n]);
    }
  }
  if (tail) {
    const __m256i mask = lanes_below(tail);
    __m256 xv[MR];
    for (int m = 0; m < MR; ++m) xv[m] = _mm256_maskload_ps(x + static_cast<size_t>(m) * in + kfull, mask);
    for (int n = 0; n < NR; ++n) {
      const __m256 wv = _mm256_maskload_ps(w + static_cast<size_t>(n) * in + kfull, mask);
      for (int m = 0; m < MR; ++m) acc[m][n] = _mm256_fmadd_ps(xv[m], wv, acc[m][n]);
    }
  }
  const __m256 zero = _mm256_setzero_ps();
  for (int m = 0; m < MR; ++m) {
    float* ym = y + static_cast<size_t>(m) * out;
    for (int n0 = 0; n0 < NR; n0 += 4) {
      const __m128 s = reduce4(acc[m][n0], n0 + 1 < NR ? acc[m][n0 + 1] : zero, n0 + 2 < NR ? acc[m][n0 + 2] : zero,
                               n0 + 3 < NR ? acc[m][n0 + 3] : zero);
      if (n0 + 4 <= NR) {
        _mm_storeu_ps(ym + n0, bias ? _mm_add_ps(s, _mm_loadu_ps(bias + n0)) : s);
      } else {
        alignas(16) float t[4];
        _mm_store_ps(t, s);
        for (int n = 0; n0 + n < NR; ++n) ym[n0 + n] = bias ? t[n] + bias[n0 + n] : t[n];
      }
    }
  }
}

// Rows [r0, r1) against outputs [o, o + NR): tiles of 3 rows, then the 1 or 2 left.
template <int NR>
BIPO_AVX2 void column(const float* w, const float* bias, const float* x, float* y, int r0, int r1, int o, int in,
                      int out, int kfull, int tail) {
  const float* wo = w + static_cast<size_t>(o) * in;
  const float* bo = bias ? bias + o : nullptr;
  int r = r0;
  for (; r + 3 <= r1; r += 3)
    tile<3, NR>(x + static_cast<size_t>(r) * in, wo, bo, y + static_cast<size_t>(r) * out + o, in, out, kfull, tail);
  if (r1 - r == 2)
    tile<2, NR>(x + static_cast<size_t>(r) * in, wo, bo, y + static_cast<size_t>(r) * out + o, in, out, kfull, tail);
  else if (r1 - r == 1)
    tile<1, NR>(x + static_cast<size_t>(r) * in, wo, bo, y + static_cast<size_t>(r) * out + o, in, out, kfull, tail);
}

BIPO_AVX2 void dense_avx2_impl(const float* w, const float* bias, const float* x, float* y, int rows, int in,
                               int out) {
  const int kfull = in & ~7, tail = in & 7;
  if (rows == 1) {
    // An AR step: one input row against every weight row, 8 outputs at a time (8 accumulators,
    // 8 weight streams), which the memory bandwidth bounds.
    int o = 0;
    for (; o + 8 <= out; o += 8)
      tile<1, 8>(x, w + static_cast<size_t>(o) * in, bias ? bias + o : nullptr, y + o, in, out, kfull, tail);
    for (; o + 4 <= out; o += 4) column<4>(w, bias, x, y, 0, 1, o, in, out, kfull, tail);
    switch (out - o) {
      case 3: column<3>(w, bias, x, y, 0, 1, o, in, out, kfull, tail); break;
      case 2: column<2>(w, bias, x, y, 0, 1, o, in, out, kfull, tail); break;
      case 1: column<1>(w, bias, x, y, 0, 1, o, in, out, kfull, tail); break;
      default: break;
    }
    return;
  }
  // Blocks of rows whose inputs stay in the L2 cache (about 256 KB) while every group of 4
  // weight rows (4 x in floats, in L1) passes over them.
  const int rb_max = std::max(3, (65536 / std::max(in, 1)) / 3 * 3);
  const int blocks = (rows + rb_max - 1) / rb_max;
  const int rb = ((rows + blocks - 1) / blocks + 2) / 3 * 3;
  for (int r0 = 0; r0 < rows; r0 += rb) {
    const int r1 = std::min(rows, r0 + rb);
    int o = 0;
    for (; o + 4 <= out; o += 4) column<4>(w, bias, x, y, r0, r1, o, in, out, kfull, tail);
    switch (out - o) {
      case 3: column<3>(w, bias, x, y, r0, r1, o, in, out, kfull, tail); break;
      case 2: column<2>(w, bias, x, y, r0, r1, o, in, out, kfull, tail); break;
      case 1: column<1>(w, bias, x, y, r0, r1, o, in, out, kfull, tail); break;
      default: break;
    }
  }
}

enum class Backend { kAuto, kAvx2, kBlas };

Backend choose_backend() {
  const char* e = std::getenv("BIPO_DENSE");
  const std::string v = e ? e : "";
  if (v == "blas" && dense_blas_available()) return Backend::kBlas;
  if (!dense_avx2_supported()) return Backend::kBlas;
  if (v == "avx2" || !dense_blas_available()) return Backend::kAvx2;
  return Backend::kAuto;
}

Backend backend() {
  static const Backend b = choose_backend();
  return b;
}

}  // namespace

bool dense_avx2_supported() {
  static const bool ok = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return ok;
}

bool dense_blas_available() { return blas_sgemv() && blas_sgemm(); }

BlasSgemm blas_sgemm() {
  static const auto f = blas_symbol<BlasSgemm>("sgemm_");
  return f;
}

const char* dense_backend() {
  switch (backend()) {
    case Backend::kAuto: return "auto";
    case Backend::kAvx2: return "avx2";
    default: return "blas";
  }
}

void dense_avx2(const float* w, const float* bias, const float* x, float* y, int rows, int in, int out) {
  if (!dense_avx2_supported()) throw Error("dense: this CPU has no AVX2 + FMA");
  if (rows <= 0 || out <= 0) return;
  if (in <= 0) {
    for (int r = 0; r < rows; ++r)
      for (int o = 0; o < out; ++o) y[static_cast<size_t>(r) * out + o] = bias ? bias[o] : 0.0f;
    return;
  }
  dense_avx2_impl(w, bias, x, y, rows, in, out);
}

void dense_blas(const float* w, const float* bias, const float* x, float* y, int rows, int in, int out) {
  const Sgemv gemv = blas_sgemv();
  const BlasSgemm gemm = blas_sgemm();
  if (!gemv || !gemm) throw Error("dense: no BLAS sgemm_/sgemv_ in this process");
  if (rows <= 0 || out <= 0) return;
  const float one = 1.0f, zero = 0.0f;
  const float beta = bias ? 1.0f : 0.0f;
  if (bias)
    for (int r = 0; r < rows; ++r) std::memcpy(y + static_cast<size_t>(r) * out, bias, sizeof(float) * out);
  if (in <= 0) {
    if (!bias) std::fill(y, y + static_cast<size_t>(rows) * out, 0.0f);
    return;
  }
  if (rows == 1) {
    // Row-major W [out, in] is column-major [in, out]: y = W^T(col) x.
    const int inc = 1;
    gemv("T", &in, &out, &one, w, &in, x, &inc, &beta, y, &inc);
  } else {
    // Column-major: Y^T [out, rows] = W^T(col) [out, in] * X^T [in, rows].
    gemm("T", "N", &out, &rows, &in, &one, w, &in, x, &in, bias ? &one : &zero, y, &out);
  }
}

void dense_forward(const float* w, const float* bias, const float* x, float* y, int rows, int in, int out) {
  const Backend b = backend();
  if (b == Backend::kAvx2 || (b == Backend::kAuto && rows < kDenseBlasMinRows))
    dense_avx2(w, bias, x, y, rows, in, out);
  else
    dense_blas(w, bias, x, y, rows, in, out);
}

}  // namespace bipo

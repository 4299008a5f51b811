#include "bipo/dense.h"

#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "bipo/error.h"

using namespace bipo;

namespace {

struct Case {
  int rows, in, out;
};

struct Data {
  std::vector<float> w, b, x;
};

Data make_data(const Case& c, unsigned seed) {
  std::mt19937 g(seed);
  std::normal_distribution<float> n;
  Data d;
  d.w.resize(static_cast<size_t>(c.in) * c.out);
  d.b.resize(static_cast<size_t>(c.out));
  d.x.resize(static_cast<size_t>(c.rows) * c.in);
  for (auto* v : {&d.w, &d.b, &d.x})
    for (auto& e : *v) e = n(g);
  return d;
}

// y = x W^T + b in double, and the bound sum |x| |w| + |b| of each element for the tolerance.
void reference(const Case& c, const Data& d, bool bias, std::vector<double>& y, std::vector<double>& bound) {
  y.assign(static_cast<size_t>(c.rows) * c.out, 0.0);
  bound.assign(y.size(), 0.0);
  for (int r = 0; r < c.rows; ++r)
    for (int o = 0; o < c.out; ++o) {
      double s = bias ? d.b[static_cast<size_t>(o)] : 0.0, a = bias ? std::fabs(d.b[static_cast<size_t>(o)]) : 0.0;
      for (int k = 0; k < c.in; ++k) {
        const double p = double(d.x[static_cast<size_t>(r) * c.in + k]) * d.w[static_cast<size_t>(o) * c.in + k];
        s += p;
        a += std::fabs(p);
      }
      y[static_cast<size_t>(r) * c.out + o] = s;
      bound[static_cast<size_t>(r) * c.out + o] = a;
    }
}

// Every edge of the kernel: rows 1-3 and past a 3-row tile, outputs past 4 and 8, the inner
// dimension below, at and past a multiple of 8, and the paper model's shapes.
const std::vector<Case> kCases = {{1, 1, 1},    {1, 7, 3},     {2, 8, 5},     {3, 9, 4},     {4, 15, 7},
                                  {5, 16, 9},   {7, 17, 13},   {11, 33, 17},  {13, 64, 12},  {52, 256, 256},
                                  {52, 1280, 30}, {1, 1280, 21}, {1, 256, 514}, {6, 1024, 11}, {200, 40, 6}};

}  // namespace

TEST_CASE("dense_avx2 and dense_blas compute x W^T + b within float rounding", "[dense]") {
  if (!dense_avx2_supported()) {
    WARN("no AVX2 + FMA on this CPU: only the BLAS path is checked");
  }
  unsigned seed = 1;
  for (const auto& c : kCases) {
    for (const bool bias : {true, false}) {
      const Data d = make_data(c, seed++);
      std::vector<double> ref, bound;
      reference(c, d, bias, ref, bound);
      std::vector<std::vector<float>> outs;
      if (dense_avx2_supported()) {
        std::vector<float> y(ref.size(), -1.0f);
        dense_avx2(d.w.data(), bias ? d.b.data() : nullptr, d.x.data(), y.data(), c.rows, c.in, c.out);
        outs.push_back(y);
      }
      if (dense_blas_available()) {
        std::vector<float> y(ref.size(), -1.0f);
        dense_blas(d.w.data(), bias ? d.b.data() : nullptr, d.x.data(), y.data(), c.rows, c.in, c.out);
        outs.push_back(y);
      }
      REQUIRE_FALSE(outs.empty());
      for (const auto& y : outs)
        for (size_t i = 0; i < y.size(); ++i) {
          INFO("rows " << c.rows << ", in " << c.in << ", out " << c.out << ", bias " << bias << ", element " << i);
          // float32 rounding of a sum of `in` products: a few ulps of the absolute sum.
          REQUIRE(std::fabs(y[i] - ref[i]) <= 4e-7 * (c.in + 2) * bound[i] + 1e-30);
        }
    }
  }
}

TEST_CASE("dense_avx2 gives each row the same bytes whatever the batch it is in", "[dense]") {
  if (!dense_avx2_supported()) {
    WARN("no AVX2 + FMA on this CPU: skipped");
    return;
  }
  // A refinement pass's shape (52 rows) against the same rows one at a time (an AR step) and
  // in batches of other sizes: every row's outputs must be bit-identical.
  const Case c{52, 40, 19};
  const Data d = make_data(c, 7);
  std::vector<float> all(static_cast<size_t>(c.rows) * c.out);
  dense_avx2(d.w.data(), d.b.data(), d.x.data(), all.data(), c.rows, c.in, c.out);
  for (const int batch : {1, 2, 4, 5, 13}) {
    std::vector<float> part(all.size(), 0.0f);
    for (int r0 = 0; r0 < c.rows; r0 += batch) {
      const int n = std::min(batch, c.rows - r0);
      dense_avx2(d.w.data(), d.b.data(), d.x.data() + static_cast<size_t>(r0) * c.in,
                 part.data() + static_cast<size_t>(r0) * c.out, n, c.in, c.out);
    }
    INFO("batches of " << batch);
    REQUIRE(std::memcmp(part.data(), all.data(), sizeof(float) * all.size()) == 0);
  }
  // And the same bytes at every call.
  std::vector<float> again(all.size());
  dense_avx2(d.w.data(), d.b.data(), d.x.data(), again.data(), c.rows, c.in, c.out);
  REQUIRE(std::memcmp(again.data(), all.data(), sizeof(float) * all.size()) == 0);
}

TEST_CASE("dense layers of no inputs give the bias, of no rows or outputs write nothing", "[dense]") {
  const float bias[3] = {1.5f, -2.0f, 0.25f};
  float y[6] = {9, 9, 9, 9, 9, 9};
  dense_forward(nullptr, bias, nullptr, y, 2, 0, 3);
  for (int r = 0; r < 2; ++r)
    for (int o = 0; o < 3; ++o) REQUIRE(y[r * 3 + o] == bias[o]);
  dense_forward(nullptr, nullptr, nullptr, y, 2, 0, 3);
  for (float v : y) REQUIRE(v == 0.0f);
  float z[2] = {7, 7};
  dense_forward(nullptr, bias, nullptr, z, 0, 4, 2);
  dense_forward(nullptr, bias, nullptr, z, 1, 4, 0);
  REQUIRE(z[0] == 7.0f);
  REQUIRE(z[1] == 7.0f);
  const std::string backend = dense_backend();
  REQUIRE((backend == "auto" || backend == "avx2" || backend == "blas"));
}

TEST_CASE("dense_forward sends each shape where the auto rule says", "[dense]") {
  if (std::string(dense_backend()) != "auto") {
    WARN("BIPO_DENSE or the CPU fixes the backend (" << dense_backend() << "): the rule is not used");
    return;
  }
  // Row counts on both sides of the bound; the bytes must be those of the backend the rule names.
  for (const Case& c : {Case{1, 256, 9}, Case{52, 256, 9}, Case{kDenseBlasMinRows - 1, 40, 5},
                        Case{kDenseBlasMinRows, 40, 5}, Case{kDenseBlasMinRows + 3, 17, 3}}) {
    const Data d = make_data(c, 11);
    std::vector<float> y(static_cast<size_t>(c.rows) * c.out), avx(y.size()), blas(y.size());
    dense_forward(d.w.data(), d.b.data(), d.x.data(), y.data(), c.rows, c.in, c.out);
    dense_avx2(d.w.data(), d.b.data(), d.x.data(), avx.data(), c.rows, c.in, c.out);
    dense_blas(d.w.data(), d.b.data(), d.x.data(), blas.data(), c.rows, c.in, c.out);
    const bool by_avx2 = c.rows < kDenseBlasMinRows;
    INFO("rows " << c.rows << ", in " << c.in << ": " << (by_avx2 ? "avx2" : "blas"));
    REQUIRE(std::memcmp(y.data(), (by_avx2 ? avx : blas).data(), sizeof(float) * y.size()) == 0);
    // The two differ somewhere, or the comparison above would not tell them apart.
    REQUIRE(std::memcmp(avx.data(), blas.data(), sizeof(float) * y.size()) != 0);
  }
}

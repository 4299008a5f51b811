#include "motion/data/normalize.h"

#include <fmt/format.h>

#include <cmath>

#include "motion/core/error.h"
#include "motion/io/npy.h"

namespace motion {

namespace {

void check_dim(const FloatArray& feats, int D, const char* what) {
  if (feats.ndim() < 1 || feats.shape.back() != D)
    throw Error(fmt::format("{}: expected features [..., {}], got {}", what, D,
                            shape_str(feats.shape)));
}

}  // namespace

Normalizer Normalizer::load(const std::string& mean_path, const std::string& std_path) {
  Normalizer n;
  n.mean = read_npy_f32(mean_path);
  n.std = read_npy_f32(std_path);
  if (n.mean.ndim() != 1 || n.mean.dim(0) < 1)
    throw Error(fmt::format("'{}': expected a mean vector [D], got {}", mean_path,
                            shape_str(n.mean.shape)));
  if (n.std.shape != n.mean.shape)
    throw Error(fmt::format("'{}': std shape {} does not match the mean's {} ('{}')", std_path,
                            shape_str(n.std.shape), shape_str(n.mean.shape), mean_path));
  for (int64_t i = 0; i < n.mean.numel(); ++i)
    if (!std::isfinite(n.mean.data[i]))
      throw Error(fmt::format("'{}': mean[{}] is not finite ({})", mean_path, i, n.mean.data[i]));
  for (int64_t i = 0; i < n.std.numel(); ++i)
    if (!(n.std.data[i] > 0) || !std::isfinite(n.std.data[i]))
      throw Error(fmt::format("'{}': std[{}] must be positive and finite, got {}", std_path, i,
                              n.std.data[i]));
  return n;
}

void Normalizer::save(const std::string& mean_path, const std::string& std_path) const {
  if (mean.ndim() != 1 || std.shape != mean.shape)
    throw Error(fmt::format("Normalizer::save: mean {} and std {} must both be [D]",
                            shape_str(mean.shape), shape_str(std.shape)));
  write_npy(mean_path, mean);
  write_npy(std_path, std);
}

FloatArray Normalizer::normalize(const FloatArray& feats) const {
  const int D = dim();
  check_dim(feats, D, "normalize");
  FloatArray out(feats.shape);
  const int64_t n = feats.numel();
  const float* m = mean.ptr();
  const float* s = std.ptr();
  for (int64_t i = 0; i < n; i += D)
    for (int d = 0; d < D; ++d) out.data[i + d] = (feats.data[i + d] - m[d]) / s[d];
  return out;
}

FloatArray Normalizer::denormalize(const FloatArray& feats) const {
  const int D = dim();
  check_dim(feats, D, "denormalize");
  FloatArray out(feats.shape);
  const int64_t n = feats.numel();
  const float* m = mean.ptr();
  const float* s = std.ptr();
  for (int64_t i = 0; i < n; i += D)
    for (int d = 0; d < D; ++d) {
      const float scaled = feats.data[i + d] * s[d];  // two roundings, as NumPy x * std + mean
      out.data[i + d] = scaled + m[d];
    }
  return out;
}

Normalizer Normalizer::with_feat_bias(double feat_bias) const {
  if (!(feat_bias > 0) || !std::isfinite(feat_bias))
    throw Error(fmt::format("with_feat_bias: feat_bias must be positive, got {}", feat_bias));
  const int D = dim();
  if (D < 8) throw Error(fmt::format("with_feat_bias: need at least 8 dims, got {}", D));
  Normalizer n = *this;
  const float fb = static_cast<float>(feat_bias);
  for (int d = 0; d < 4; ++d) n.std.data[d] = n.std.data[d] / fb;
  for (int d = D - 4; d < D; ++d) n.std.data[d] = n.std.data[d] / fb;
  return n;
}

StatsAccumulator::StatsAccumulator(int feature_dim)
    : dim_(feature_dim), mean_(feature_dim, 0.0), m2_(feature_dim, 0.0) {
  if (feature_dim < 20 || (feature_dim + 1) % 12 != 0)
    throw Error(fmt::format("StatsAccumulator: feature dim {} is not 12 J - 1 for a joint count J "
                            "(263 for t2m, 251 for kit)",
                            feature_dim));
}

void StatsAccumulator::add(const FloatArray& feats) {
  if (feats.ndim() != 2 || feats.dim(1) != dim_)
    throw Error(fmt::format("StatsAccumulator: expected features [N, {}], got {}", dim_,
                            shape_str(feats.shape)));
  const int64_t n = feats.dim(0);
  if (n == 0) return;
  for (int64_t i = 0; i < feats.numel(); ++i)
    if (!std::isfinite(feats.data[i]))
      throw Error(fmt::format("StatsAccumulator: non-finite value {} at row {}, dim {}",
                              feats.data[i], i / dim_, i % dim_));
  // Two-pass mean and M2 of this clip, merged with Chan et al.'s pairwise update: stable in
  // float64 over a whole dataset, unlike raw sums of squares.
  std::vector<double> m(dim_, 0.0), q(dim_, 0.0);
  for (int64_t r = 0; r < n; ++r)
    for (int d = 0; d < dim_; ++d) m[d] += feats.data[r * dim_ + d];
  for (int d = 0; d < dim_; ++d) m[d] /= static_cast<double>(n);
  for (int64_t r = 0; r < n; ++r)
    for (int d = 0; d < dim_; ++d) {
      const double e = feats.data[r * dim_ + d] - m[d];
      q[d] += e * e;
    }
  const double na = static_cast<double>(n_rows_), nb = static_cast<double>(n);
  const double nt = na + nb;
  for (int d = 0; d < dim_; ++d) {
    const double delta = m[d] - mean_[d];
    mean_[d] += delta * nb / nt;
    m2_[d] += q[d] + delta * delta * na * nb / nt;
  }
  n_rows_ += n;
}

Normalizer StatsAccumulator::finish() const {
  if (n_rows_ == 0) throw Error("StatsAccumulator: no rows were added");
  const int J = (dim_ + 1) / 12;
  std::vector<double> sd(dim_);
  for (int d = 0; d < dim_; ++d) sd[d] = std::sqrt(m2_[d] / static_cast<double>(n_rows_));
  // cal_mean_variance: each of the 7 groups takes the mean of its std values.
  const int bounds[8] = {0, 1, 3, 4, 4 + 3 * (J - 1), 4 + 9 * (J - 1), 4 + 9 * (J - 1) + 3 * J,
                         dim_};
  for (int g = 0; g < 7; ++g) {
    double s = 0;
    for (int d = bounds[g]; d < bounds[g + 1]; ++d) s += sd[d];
    s /= bounds[g + 1] - bounds[g];
    for (int d = bounds[g]; d < bounds[g + 1]; ++d) sd[d] = s;
  }
  Normalizer n;
  n.mean = FloatArray({dim_});
  n.std = FloatArray({dim_});
  for (int d = 0; d < dim_; ++d) {
    n.mean.data[d] = static_cast<float>(mean_[d]);
    n.std.data[d] = static_cast<float>(sd[d]);
  }
  return n;
}

}  // namespace motion

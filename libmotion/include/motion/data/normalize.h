// Mean/Std normalization of features and the dataset statistics (spec section 8).
#pragma once

#include <string>
#include <vector>

#include "motion/core/array.h"
#include "motion/core/parts.h"

namespace motion {

struct Normalizer {
  FloatArray mean;  // [D]
  FloatArray std;   // [D]

  // Loads Mean.npy / Std.npy; checks shapes match, std > 0 and finite.
  static Normalizer load(const std::string& mean_path, const std::string& std_path);
  void save(const std::string& mean_path, const std::string& std_path) const;  // atomic
  int dim() const { return static_cast<int>(mean.numel()); }

  FloatArray normalize(const FloatArray& feats) const;    // (x - mean) / std, feats [N, D]
  FloatArray denormalize(const FloatArray& feats) const;  // x * std + mean
  // T2M-style training weighting: std of the root dims (0..3) and the foot-contact dims
  // (last 4) divided by `feat_bias` (default 5).
  Normalizer with_feat_bias(double feat_bias = 5.0) const;
};

// Accumulates HumanML3D's statistics over clips (cal_mean_variance): mean and population std
// (ddof 0) over all rows of all clips (float64, numerically stable merging), then std averaged
// within each of the 7 feature groups of spec 4.11 (for D = 12 J - 1, J joints).
class StatsAccumulator {
 public:
  explicit StatsAccumulator(int feature_dim = 263);
  void add(const FloatArray& feats);  // [N, D]; throws on a wrong dim or NaN
  int64_t n_rows() const { return n_rows_; }
  Normalizer finish() const;

 private:
  int dim_;
  int64_t n_rows_ = 0;
  std::vector<double> mean_, m2_;  // running mean and sum of squared deviations (Chan et al.)
};

}  // namespace motion

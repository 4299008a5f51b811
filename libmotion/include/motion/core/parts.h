// The body-part split of BiPO/ParCo (`whole2parts` / `parts2whole`): HumanML3D's 263 dims into
// Root 7, R_Leg 50, L_Leg 50, Backbone 60, R_Arm 60, L_Arm 60. KIT's 251 dims use the same six
// names: Root 7, R_Leg 62 (joints 11-15), L_Leg 62 (16-20), Backbone 48 (1-4), R_Arm 48
// (3, 5, 6, 7), L_Arm 48 (3, 8, 9, 10); the shared joint is 3 instead of 9.
#pragma once

#include <string>
#include <vector>

#include "motion/core/array.h"

namespace motion {

// A data-driven split: which feature indices each part holds, in part order.
struct PartLayout {
  std::string name;                          // "t2m" or "kit"
  int feature_dim = 0;                       // 263 or 251
  std::vector<std::string> part_names;       // t2m: Root, R_Leg, L_Leg, Backbone, R_Arm, L_Arm
  std::vector<std::vector<int>> indices;     // [n_parts][D_p] feature index of each part slot
  // Merge rule for indices that appear in several parts: the value is the mean of the copies,
  // summed in this part order (t2m: L_Arm, R_Arm, Backbone, as parts2whole's 'Avg').
  std::vector<int> shared_sum_order;

  int n_parts() const { return static_cast<int>(part_names.size()); }
  int part_dim(int p) const { return static_cast<int>(indices[p].size()); }
  // Index of a part by name (case-sensitive, as in the official code); throws motion::Error
  // listing the valid names.
  int part_index(const std::string& name) const;

  static const PartLayout& t2m();
  static const PartLayout& kit();
  static const PartLayout& by_feature_dim(int dim);
};

// feats: [..., T, D] -> n_parts arrays [..., T, D_p] (any leading dims). Throws motion::Error
// with the expected and actual shape.
std::vector<FloatArray> split_parts(const FloatArray& feats, const PartLayout& layout = PartLayout::t2m());
// parts: n_parts arrays [..., T, D_p] with equal leading dims -> [..., T, D]. Shared indices
// are averaged in float32, summed in shared_sum_order (bit-identical to parts2whole 'Avg').
FloatArray merge_parts(const std::vector<FloatArray>& parts, const PartLayout& layout = PartLayout::t2m());

}  // namespace motion

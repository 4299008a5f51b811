#include "motion/core/parts.h"

#include <fmt/format.h>

#include "motion/core/error.h"

namespace motion {

namespace {

struct PartSpec {
  std::string name;
  std::vector<int> joints;  // each adds ric(3), rot6d(6), local velocity(3)
  int foot_begin = -1;      // offset of two foot-contact dims from the first contact dim
};

// whole2parts: Root = dims 0..3 + the root's local velocity; every other part is joint-major
// [ric, rot6d, vel] per joint, legs followed by their two foot-contact dims.
PartLayout build_layout(const std::string& name, int n_joints, const std::vector<PartSpec>& specs,
                        std::vector<int> shared_sum_order) {
  PartLayout L;
  L.name = name;
  const int J = n_joints;
  L.feature_dim = 4 + 12 * J - 5;
  const int rot0 = 4 + 3 * (J - 1), vel0 = 4 + 9 * (J - 1), foot0 = L.feature_dim - 4;
  L.part_names.push_back("Root");
  L.indices.push_back({0, 1, 2, 3, vel0, vel0 + 1, vel0 + 2});
  for (const auto& s : specs) {
    std::vector<int> idx;
    for (int j : s.joints) {
      for (int k = 0; k < 3; ++k) idx.push_back(4 + 3 * (j - 1) + k);
      for (int k = 0; k < 6; ++k) idx.push_back(rot0 + 6 * (j - 1) + k);
      for (int k = 0; k < 3; ++k) idx.push_back(vel0 + 3 * j + k);
    }
    if (s.foot_begin >= 0) {
      idx.push_back(foot0 + s.foot_begin);
      idx.push_back(foot0 + s.foot_begin + 1);
    }
    L.part_names.push_back(s.name);
    L.indices.push_back(std::move(idx));
  }
  L.shared_sum_order = std::move(shared_sum_order);
  return L;
}

// For every feature index, the (part, slot) copies in merge summation order.
struct Source {
  int part, slot;
};
std::vector<std::vector<Source>> sources_of(const PartLayout& L) {
  std::vector<std::vector<Source>> src(L.feature_dim);
  std::vector<int> order = L.shared_sum_order;
  for (int p = 0; p < L.n_parts(); ++p) {
    bool listed = false;
    for (int q : order) listed |= q == p;
    if (!listed) order.push_back(p);
  }
  for (int p : order)
    for (int s = 0; s < L.part_dim(p); ++s) src[L.indices[p][s]].push_back({p, s});
  for (int d = 0; d < L.feature_dim; ++d)
    if (src[d].empty())
      throw Error(fmt::format("part layout '{}': feature index {} is in no part", L.name, d));
  return src;
}

}  // namespace

int PartLayout::part_index(const std::string& n) const {
  for (int p = 0; p < n_parts(); ++p)
    if (part_names[p] == n) return p;
  std::string names;
  for (const auto& s : part_names) names += (names.empty() ? "" : ", ") + s;
  throw Error(fmt::format("unknown body part '{}' (layout '{}' has: {})", n, name, names));
}

const PartLayout& PartLayout::t2m() {
  static const PartLayout L = build_layout("t2m", 22,
                                           {{"R_Leg", {2, 5, 8, 11}, 2},
                                            {"L_Leg", {1, 4, 7, 10}, 0},
                                            {"Backbone", {3, 6, 9, 12, 15}, -1},
                                            {"R_Arm", {9, 14, 17, 19, 21}, -1},
                                            {"L_Arm", {9, 13, 16, 18, 20}, -1}},
                                           {5, 4, 3});
  return L;
}

// ParCo/BiPO kit mode: Root 7, R_Leg 62, L_Leg 62, Backbone 48, R_Arm 48, L_Arm 48; joint 3 is
// shared by Backbone (slot 2) and both arms (slot 0).
const PartLayout& PartLayout::kit() {
  static const PartLayout L = build_layout("kit", 21,
                                           {{"R_Leg", {11, 12, 13, 14, 15}, 2},
                                            {"L_Leg", {16, 17, 18, 19, 20}, 0},
                                            {"Backbone", {1, 2, 3, 4}, -1},
                                            {"R_Arm", {3, 5, 6, 7}, -1},
                                            {"L_Arm", {3, 8, 9, 10}, -1}},
                                           {5, 4, 3});
  return L;
}

const PartLayout& PartLayout::by_feature_dim(int dim) {
  if (dim == t2m().feature_dim) return t2m();
  if (dim == kit().feature_dim) return kit();
  throw Error(fmt::format("no part layout has feature dim {} (t2m: {}, kit: {})", dim,
                          t2m().feature_dim, kit().feature_dim));
}

std::vector<FloatArray> split_parts(const FloatArray& feats, const PartLayout& L) {
  const int D = L.feature_dim;
  if (feats.ndim() < 2 || feats.shape.back() != D)
    throw Error(fmt::format("split_parts: expected features [..., T, {}] ({} layout), got {}", D,
                            L.name, shape_str(feats.shape)));
  const int64_t rows = feats.numel() / D;
  std::vector<FloatArray> parts;
  parts.reserve(L.n_parts());
  for (int p = 0; p < L.n_parts(); ++p) {
    Shape s = feats.shape;
    s.back() = L.part_dim(p);
    FloatArray a(s);
    const int dp = L.part_dim(p);
    const int* idx = L.indices[p].data();
    for (int64_t r = 0; r < rows; ++r) {
      const float* in = feats.ptr() + r * D;
      float* out = a.ptr() + r * dp;
      for (int k = 0; k < dp; ++k) out[k] = in[idx[k]];
    }
    parts.push_back(std::move(a));
  }
  return parts;
}

FloatArray merge_parts(const std::vector<FloatArray>& parts, const PartLayout& L) {
  if (static_cast<int>(parts.size()) != L.n_parts())
    throw Error(fmt::format("merge_parts: expected {} parts ({} layout), got {}", L.n_parts(),
                            L.name, parts.size()));
  Shape lead = parts[0].shape;
  if (lead.size() < 2)
    throw Error(fmt::format("merge_parts: part '{}' must be [..., T, {}], got {}",
                            L.part_names[0], L.part_dim(0), shape_str(lead)));
  lead.pop_back();
  for (int p = 0; p < L.n_parts(); ++p) {
    Shape want = lead;
    want.push_back(L.part_dim(p));
    if (parts[p].shape != want)
      throw Error(fmt::format("merge_parts: part '{}' must be {}, got {}", L.part_names[p],
                              shape_str(want), shape_str(parts[p].shape)));
  }
  const std::vector<std::vector<Source>> src = sources_of(L);
  Shape s = lead;
  s.push_back(L.feature_dim);
  FloatArray out(s);
  const int64_t rows = shape_numel(lead);
  const int D = L.feature_dim;
  for (int64_t r = 0; r < rows; ++r) {
    float* o = out.ptr() + r * D;
    for (int d = 0; d < D; ++d) {
      const auto& c = src[d];
      float v = parts[c[0].part].data[r * L.part_dim(c[0].part) + c[0].slot];
      if (c.size() > 1) {
        // parts2whole 'Avg': (L_Arm + R_Arm + Backbone) / 3 in float32, in that order.
        for (size_t k = 1; k < c.size(); ++k)
          v += parts[c[k].part].data[r * L.part_dim(c[k].part) + c[k].slot];
        v /= static_cast<float>(c.size());
      }
      o[d] = v;
    }
  }
  return out;
}

}  // namespace motion

#include "motion/core/splice.h"

#include <fmt/format.h>

#include <algorithm>

#include "motion/core/error.h"

namespace motion {

FloatArray splice_edit(const FloatArray& original, const FloatArray& edited, const std::vector<EditRange>& edits,
                       int crossfade, const PartLayout& layout) {
  if (original.ndim() != 2 || edited.ndim() != 2 || original.dim(1) != edited.dim(1))
    throw Error(fmt::format("splice: original {} and edited {} must be (T, D) with the same D",
                            shape_str(original.shape), shape_str(edited.shape)));
  if (crossfade < 0) throw Error(fmt::format("splice: cross-fade must be >= 0 frames, got {}", crossfade));
  const int64_t T = original.dim(0), T2 = edited.dim(0), D = original.dim(1);
  FloatArray out({T2, D});
  // Start from the original where it exists, the edit past its end.
  for (int64_t t = 0; t < T2; ++t) {
    const float* src = t < T ? original.ptr() + t * D : edited.ptr() + t * D;
    std::copy(src, src + D, out.ptr() + t * D);
  }
  for (const auto& e : edits) {
    if (e.begin < 0 || e.end > T2 || e.begin >= e.end || e.begin > T)
      throw Error(fmt::format("splice: edit frames [{}, {}) are outside the motion ({} frames, {} edited)", e.begin,
                              e.end, T, T2));
    std::vector<int> dims;
    if (e.parts.empty()) {
      for (int d = 0; d < D; ++d) dims.push_back(d);
    } else {
      if (D != layout.feature_dim)
        throw Error(fmt::format("splice: part edits need {}-dim features, got {}", layout.feature_dim, D));
      std::vector<bool> take(D, false);
      for (const auto& p : e.parts)
        for (int d : layout.indices[layout.part_index(p)]) take[d] = true;
      for (int d = 0; d < D; ++d)
        if (take[d]) dims.push_back(d);
    }
    const int64_t n = e.end - e.begin;
    const int64_t c = std::min<int64_t>(crossfade, n / 2);
    for (int64_t t = e.begin; t < e.end; ++t) {
      // Weight of the edit: ramps up after the start border and down before the end border,
      // except at the motion's ends and past the original's end (nothing to blend with).
      double w = 1.0;
      if (e.begin > 0 && t - e.begin < c) w = std::min(w, double(t - e.begin + 1) / (c + 1));
      if (e.end < std::min(T, T2) && e.end - 1 - t < c) w = std::min(w, double(e.end - t) / (c + 1));
      if (t >= T) w = 1.0;
      const float* a = original.ptr() + std::min(t, T - 1) * D;
      const float* b = edited.ptr() + t * D;
      float* o = out.ptr() + t * D;
      for (int d : dims) o[d] = w == 1.0 ? b[d] : static_cast<float>((1.0 - w) * a[d] + w * b[d]);
    }
  }
  return out;
}

}  // namespace motion

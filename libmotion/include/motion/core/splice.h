// Splicing edited motion back into the original: frames (and, for body-part edits, feature
// dims) outside the edit stay exactly the original's; inside, the edited frames replace them,
// with a short linear cross-fade just inside each border so that the seam does not jump.
#pragma once

#include <vector>

#include "motion/core/array.h"
#include "motion/core/parts.h"
#include "motion/core/record.h"

namespace motion {

// original [T, D], edited [T', D] (decoded features of the edited tokens; T' != T only for
// length-changing edits, whose frames past T come from `edited`). `edits` are half-open frame
// ranges with the parts they regenerated (empty = all dims; else the dims `layout` assigns to
// those parts, a shared joint counting as edited if any of its parts is). `crossfade` frames
// (>= 0) at each inner border blend original -> edited with weights k / (crossfade + 1); no
// blend at the motion's ends or where the original ends. Returns [T', D]. Throws motion::Error
// on a dim mismatch, a range outside the motion or an unknown part.
FloatArray splice_edit(const FloatArray& original, const FloatArray& edited, const std::vector<EditRange>& edits,
                       int crossfade, const PartLayout& layout = PartLayout::t2m());

}  // namespace motion

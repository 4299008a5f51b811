// Private pieces shared by skeleton.cpp and features.cpp.
#pragma once

#include <vector>

#include "motion/core/skeleton.h"
#include "quat.h"

namespace motion {
namespace detail {

// SciPy `gaussian_filter1d(x, sigma, mode='nearest')` with truncate 4.0 (radius
// int(4 sigma + 0.5)) on n values spaced `stride` apart. in and out must not alias.
void gaussian_filter_nearest(const double* in, double* out, int n, int stride, double sigma);

// The IK root rotations of spec 4.6 for joints [T, J, 3] (double, row-major): per frame the
// facing vector from the skeleton's face joints in the reference's IK order, optionally
// smoothed (sigma 20), normalised, r[t] = qbetween(f[t], +Z), r[0] = identity.
// `scratch` is resized to 6 T doubles. Throws motion::Error naming `what` on a zero facing vector.
void ik_root_rotations(const Skeleton& skel, const double* joints, int n_frames, bool smooth,
                       Quat* r_out, std::vector<double>& scratch, const char* what);

}  // namespace detail
}  // namespace motion

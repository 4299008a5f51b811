// Helpers for the golden tests on shared/data/humanml3d-samples.
#pragma once

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "motion/core/array.h"
#include "motion/core/features.h"
#include "motion/io/npy.h"
#include "test_data.h"

namespace sample_clips {

struct Clip {
  std::string id;
  motion::FloatArray features;  // new_joint_vecs [N, 263]
  motion::FloatArray joints;    // new_joints [N, 22, 3]
};

// Every clip of the sample folder (skips the test when the data is absent).
inline std::vector<Clip> load_all() {
  const std::string root = bipo_test::data_path("humanml3d-samples");
  std::vector<std::string> ids;
  for (const auto& e : std::filesystem::directory_iterator(root + "/new_joint_vecs"))
    if (e.path().extension() == ".npy") ids.push_back(e.path().stem().string());
  std::sort(ids.begin(), ids.end());
  std::vector<Clip> clips;
  for (const auto& id : ids) {
    Clip c;
    c.id = id;
    c.features = motion::read_npy_f32(root + "/new_joint_vecs/" + id + ".npy");
    c.joints = motion::read_npy_f32(root + "/new_joints/" + id + ".npy");
    clips.push_back(std::move(c));
  }
  return clips;
}

inline motion::DoubleArray to_double(const motion::FloatArray& a) {
  motion::DoubleArray d(a.shape);
  for (int64_t i = 0; i < a.numel(); ++i) d.data[i] = a.data[i];
  return d;
}

// qrot for a (w, x, y, z) quaternion.
inline void qrot(const double* q, const double* v, double* out) {
  const double u[3] = {q[1], q[2], q[3]};
  const double uv[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2],
                        u[0] * v[1] - u[1] * v[0]};
  const double uuv[3] = {u[1] * uv[2] - u[2] * uv[1], u[2] * uv[0] - u[0] * uv[2],
                         u[0] * uv[1] - u[1] * uv[0]};
  for (int k = 0; k < 3; ++k) out[k] = v[k] + 2 * (q[0] * uv[k] + uuv[k]);
}

// "Raw-equivalent" joints of spec 12.3: J [N, J, 3] plus the dropped last raw frame rebuilt
// from the last row's local velocities: P_last = J[N-1] + qrot(qinv(rq[N-1]), lvel[N-1]).
inline motion::DoubleArray with_rebuilt_last_frame(const motion::DoubleArray& features,
                                                    const motion::DoubleArray& joints,
                                                    int n_joints) {
  const int64_t N = joints.dim(0);
  const int64_t D = features.dim(1);
  motion::DoubleArray rot;
  motion::recover_root(features, &rot, nullptr);
  motion::DoubleArray P({N + 1, n_joints, 3});
  std::copy(joints.data.begin(), joints.data.end(), P.data.begin());
  const double* q = rot.ptr() + 4 * (N - 1);
  const double qi[4] = {q[0], -q[1], -q[2], -q[3]};
  const double* lvel = features.ptr() + (N - 1) * D + 4 + 9 * (n_joints - 1);
  for (int j = 0; j < n_joints; ++j) {
    double d[3];
    qrot(qi, lvel + 3 * j, d);
    for (int k = 0; k < 3; ++k)
      P.data[(N * n_joints + j) * 3 + k] = joints.data[((N - 1) * n_joints + j) * 3 + k] + d[k];
  }
  return P;
}

// Max |a - b| over rows [r0, r1) and dims [d0, d1) of two [N, D] arrays.
template <typename A, typename B>
double max_diff(const A& a, const B& b, int64_t r0, int64_t r1, int d0, int d1) {
  const int64_t D = a.dim(1);
  double m = 0;
  for (int64_t r = r0; r < r1; ++r)
    for (int d = d0; d < d1; ++d)
      m = std::max(m, std::abs(static_cast<double>(a.data[r * D + d]) -
                               static_cast<double>(b.data[r * D + d])));
  return m;
}

template <typename A, typename B>
double max_abs_diff(const A& a, const B& b) {
  double m = 0;
  for (int64_t i = 0; i < a.numel(); ++i)
    m = std::max(m, std::abs(static_cast<double>(a.data[i]) - static_cast<double>(b.data[i])));
  return m;
}

}  // namespace sample_clips

// Features, mirroring, parts and Mean/Std statistics (motion/core, motion/data/normalize.h).
#include <pybind11/stl.h>

#include <algorithm>
#include <cmath>
#include <optional>

#include "arrays.h"
#include "common.h"
#include "motion/core/features.h"
#include "motion/core/mirror.h"
#include "motion/core/parts.h"
#include "motion/data/normalize.h"

namespace bipo_py {
namespace {

using motion::DoubleArray;
using motion::FloatArray;
using motion::Skeleton;

const Skeleton& skeleton_of_joints(const py::array& j) {
  if (j.ndim() != 3 || j.shape(2) != 3)
    throw motion::Error("joints: expected [T, J, 3], got " +
                        motion::shape_str(motion::Shape(j.shape(), j.shape() + j.ndim())));
  return Skeleton::by_joint_count(static_cast<int>(j.shape(1)));
}

const Skeleton& skeleton_of_features(const py::array& f) {
  if (f.ndim() < 1) throw motion::Error("features: expected [N, D], got a 0-d array");
  return Skeleton::by_feature_dim(static_cast<int>(f.shape(f.ndim() - 1)));
}

// Runs fn(Array<T>) -> Array<T> in the input's float dtype with the GIL released.
template <typename F32, typename F64>
py::array by_dtype(const py::handle& obj, const std::string& what, F32 f32, F64 f64) {
  const py::array a = as_array(obj);
  require_float(a, what);
  if (is_f64(a)) {
    DoubleArray in = to_array<double>(a, what);
    DoubleArray out;
    {
      py::gil_scoped_release nogil;
      out = f64(in);
    }
    return to_numpy(std::move(out));
  }
  FloatArray in = to_array<float>(a, what);
  FloatArray out;
  {
    py::gil_scoped_release nogil;
    out = f32(in);
  }
  return to_numpy(std::move(out));
}

template <typename T>
motion::Array<float> to_float(const motion::Array<T>& a) {
  if constexpr (std::is_same_v<T, float>) {
    return a;
  } else {
    FloatArray f(a.shape);
    for (size_t i = 0; i < a.data.size(); ++i) f.data[i] = static_cast<float>(a.data[i]);
    return f;
  }
}

template <typename T>
void check_joints_t(const motion::Array<T>& j, const Skeleton& s) {
  motion::check_joints(to_float(j), s, "joints");
}

// op(features, skeleton) in the input's float dtype after the features checks (GIL released).
template <typename Op>
py::array on_features(const py::handle& obj, Op op) {
  const py::array a = as_array(obj);
  require_float(a, "features");
  const Skeleton& s = skeleton_of_features(a);
  return by_dtype(
      a, "features",
      [&](const FloatArray& f) {
        motion::check_features(f, s, "features");
        return op(f, s);
      },
      [&](const DoubleArray& f) {
        motion::check_features(to_float(f), s, "features");
        return op(f, s);
      });
}

// op(joints, skeleton) likewise, after the joints checks.
template <typename Op>
py::array on_joints(const py::handle& obj, Op op) {
  const py::array a = as_array(obj);
  require_float(a, "joints");
  const Skeleton& s = skeleton_of_joints(a);
  return by_dtype(
      a, "joints",
      [&](const FloatArray& j) {
        check_joints_t(j, s);
        return op(j, s);
      },
      [&](const DoubleArray& j) {
        check_joints_t(j, s);
        return op(j, s);
      });
}

FloatArray float_features(const py::handle& obj, const std::string& what) {
  return to_array<float>(as_array(obj), what);
}

// The tools' finite check (app::require_finite), for the functions that do not check themselves.
void require_finite(const FloatArray& a, const std::string& what) {
  const int64_t row = a.ndim() > 1 ? a.numel() / std::max<int64_t>(1, a.dim(0)) : 1;
  for (int64_t i = 0; i < a.numel(); ++i)
    if (!std::isfinite(a.data[i]))
      throw motion::Error(what + ": expected finite values, got " + std::to_string(a.data[i]) +
                          " at frame " + std::to_string(i / row) + ", column " +
                          std::to_string(i % row));
}

motion::Normalizer make_normalizer(const py::handle& mean, const py::handle& std) {
  motion::Normalizer n;
  n.mean = float_features(mean, "mean");
  n.std = float_features(std, "std");
  if (n.mean.ndim() != 1 || n.std.shape != n.mean.shape)
    throw motion::Error("mean/std: expected two [D] arrays, got " +
                        motion::shape_str(n.mean.shape) + " and " + motion::shape_str(n.std.shape));
  for (int64_t i = 0; i < n.std.numel(); ++i)
    if (!(n.std.data[i] > 0) || !std::isfinite(n.std.data[i]) || !std::isfinite(n.mean.data[i]))
      throw motion::Error("mean/std: expected finite values and std > 0, got mean " +
                          std::to_string(n.mean.data[i]) + ", std " +
                          std::to_string(n.std.data[i]) + " at dim " + std::to_string(i));
  return n;
}

class Stats {
 public:
  explicit Stats(int feature_dim) : acc_(feature_dim) {}
  void add(const py::handle& obj) {
    FloatArray f = float_features(obj, "features");
    py::gil_scoped_release nogil;
    acc_.add(f);
  }
  int64_t n_rows() const { return acc_.n_rows(); }
  motion::Normalizer finish(std::optional<double> feat_bias) const {
    if (acc_.n_rows() == 0) throw motion::Error("Stats: no feature frames to average");
    auto n = acc_.finish();
    return feat_bias ? n.with_feat_bias(*feat_bias) : n;
  }

 private:
  motion::StatsAccumulator acc_;
};

}  // namespace

namespace {

// op(normalizer, features) on float32 features [N, D] with the GIL released, as motion-norm.
template <typename Op>
py::array with_normalizer(const py::handle& features, const py::handle& mean, const py::handle& std, Op op) {
  const auto n = make_normalizer(mean, std);
  FloatArray f = float_features(features, "features");
  FloatArray out;
  {
    py::gil_scoped_release nogil;
    motion::check_features(f, Skeleton::by_feature_dim(n.dim()), "features");
    out = op(n, f);
  }
  return to_numpy(std::move(out));
}

}  // namespace

void bind_core(py::module_& m) {
  m.def(
      "extract_features",
      [](const py::handle& joints, bool uniform_skeleton, double feet_threshold) {
        const py::array a = as_array(joints);
        require_float(a, "joints");
        motion::FeatureOptions opt;
        opt.skeleton = &skeleton_of_joints(a);
        opt.uniform_skeleton = uniform_skeleton;
        opt.feet_threshold = feet_threshold;
        opt.validate();
        return by_dtype(
            a, "joints", [&](const FloatArray& j) { return motion::extract_features(j, opt); },
            [&](const DoubleArray& j) { return motion::extract_features(j, opt); });
      },
      py::arg("joints"), py::arg("uniform_skeleton") = true, py::arg("feet_threshold") = -1.0,
      R"(HumanML3D's 263-dim features of joint positions (process_file), as motion-features.

joints: [T, 22, 3] (or KIT [T, 21, 3]) float32/float64, metres, Y up, T >= 2.
Returns [T-1, 263] (KIT: 251) in the input's dtype. uniform_skeleton=False skips the
retarget to the target bone lengths; feet_threshold < 0 uses the skeleton's own.
Raises ValueError on a wrong shape or dtype, NaN/inf or a degenerate pose.)");
  m.def(
      "recover_joints",
      [](const py::handle& features) {
        return on_features(features, [](const auto& f, const Skeleton& s) { return motion::recover_joints(f, s); });
      },
      py::arg("features"),
      R"(Joint positions of unnormalized features (recover_from_ric).

features: [N, 263] (KIT [N, 251]) float32/float64. Returns [N, 22, 3] in the input's dtype.)");
  m.def(
      "recover_root",
      [](const py::handle& features) {
        DoubleArray f = to_array<double>(as_array(features), "features");
        motion::check_features(
            to_float(f), Skeleton::by_feature_dim(f.ndim() == 2 ? static_cast<int>(f.dim(1)) : 0),
            "features");
        DoubleArray rot, pos;
        {
          py::gil_scoped_release nogil;
          motion::recover_root(f, &rot, &pos);
        }
        return py::make_tuple(to_numpy(std::move(rot)), to_numpy(std::move(pos)));
      },
      py::arg("features"),
      R"(The root's heading quaternions [N, 4] (w, x, y, z) and positions [N, 3], float64
(recover_root_rot_pos), of features [N, D].)");
  m.def(
      "mirror_joints",
      [](const py::handle& joints) {
        return on_joints(joints, [](const auto& j, const Skeleton& s) { return motion::mirror_joints(j, s); });
      },
      py::arg("joints"),
      R"(Left/right mirror of joints [T, J, 3]: x negated, left and right joints swapped.
Same shape and dtype. motion-mirror's joints path.)");
  m.def(
      "mirror_features",
      [](const py::handle& features) {
        return on_features(features, [](const auto& f, const Skeleton& s) { return motion::mirror_features(f, s); });
      },
      py::arg("features"),
      R"(The exact left/right mirror of unnormalized features [N, 263] (an involution).
Same shape and dtype. motion-mirror's features path.)");
  m.def(
      "mirror_caption", [](const std::string& text) { return motion::mirror_caption(text); },
      py::arg("text"),
      R"(Swaps left/right, clockwise/counterclockwise and the other direction words, keeping case:
"Turns LEFT, then right." -> "Turns RIGHT, then left.")");

  m.def(
      "part_names", [] { return motion::PartLayout::t2m().part_names; },
      "The six body parts in order: Root, R_Leg, L_Leg, Backbone, R_Arm, L_Arm.");
  m.def(
      "split_parts",
      [](const py::handle& features) {
        FloatArray f = float_features(features, "features");
        if (f.ndim() < 1) throw motion::Error("features: expected [..., T, D], got a 0-d array");
        require_finite(f, "features");
        const auto& layout = motion::PartLayout::by_feature_dim(static_cast<int>(f.shape.back()));
        std::vector<FloatArray> parts;
        {
          py::gil_scoped_release nogil;
          parts = motion::split_parts(f, layout);
        }
        py::list out;
        for (auto& p : parts) out.append(to_numpy(std::move(p)));
        return out;
      },
      py::arg("features"),
      R"(The six-part split (whole2parts): features [..., T, 263] -> a list of six float32 arrays
[..., T, D_p] with D_p = 7, 50, 50, 60, 60, 60 (Root, R_Leg, L_Leg, Backbone, R_Arm, L_Arm).)");
  m.def(
      "merge_parts",
      [](const py::sequence& parts) {
        std::vector<FloatArray> in;
        int total = 0;
        for (size_t i = 0; i < parts.size(); ++i) {
          in.push_back(float_features(parts[i], "part " + std::to_string(i)));
          require_finite(in.back(), "part " + std::to_string(i));
          total += in.back().ndim() ? static_cast<int>(in.back().shape.back()) : 0;
        }
        const motion::PartLayout* l = &motion::PartLayout::t2m();
        int kit_total = 0;
        for (const auto& ix : motion::PartLayout::kit().indices)
          kit_total += static_cast<int>(ix.size());
        if (total == kit_total) l = &motion::PartLayout::kit();
        FloatArray out;
        {
          py::gil_scoped_release nogil;
          out = motion::merge_parts(in, *l);
        }
        return to_numpy(std::move(out));
      },
      py::arg("parts"),
      R"(parts2whole: six part arrays [..., T, D_p] -> features [..., T, 263] float32; the joint
shared by the arms and the backbone is averaged (bit-identical to the official 'Avg').)");

  py::class_<Stats>(m, "Stats",
                    R"(HumanML3D's dataset statistics (cal_mean_variance), as motion-stats:
mean and population std over every frame of every clip (float64, numerically stable), then the
std averaged within each of the seven feature groups.

    s = Stats(); s.add(f1); s.add(f2); mean, std = s.finish())")
      .def(py::init<int>(), py::arg("feature_dim") = 263)
      .def("add", &Stats::add, py::arg("features"), "Adds one clip's unnormalized features [N, D].")
      .def_property_readonly("n_rows", &Stats::n_rows, "Frames added so far.")
      .def(
          "finish",
          [](const Stats& s, std::optional<double> feat_bias) {
            auto n = s.finish(feat_bias);
            return py::make_tuple(to_numpy(std::move(n.mean)), to_numpy(std::move(n.std)));
          },
          py::arg("feat_bias") = py::none(),
          R"((mean [D], std [D]) float32. feat_bias (motion-stats --feat-bias) divides the std of the
root and foot-contact dims by it, the T2M training weighting.)")
      .def(
          "save",
          [](const Stats& s, const py::handle& mean_path, const py::handle& std_path,
             std::optional<double> feat_bias) {
            s.finish(feat_bias).save(path_str(mean_path), path_str(std_path));
          },
          py::arg("mean_path"), py::arg("std_path"), py::arg("feat_bias") = py::none(),
          "Writes Mean.npy and Std.npy (float32 [D], atomically), as motion-stats.");

  m.def(
      "normalize",
      [](const py::handle& features, const py::handle& mean, const py::handle& std) {
        return with_normalizer(features, mean, std, [](const auto& n, const FloatArray& f) { return n.normalize(f); });
      },
      py::arg("features"), py::arg("mean"), py::arg("std"),
      "(features - mean) / std in float32, as motion-norm. features [N, D], mean and std [D].");
  m.def(
      "denormalize",
      [](const py::handle& features, const py::handle& mean, const py::handle& std) {
        return with_normalizer(features, mean, std,
                               [](const auto& n, const FloatArray& f) { return n.denormalize(f); });
      },
      py::arg("features"), py::arg("mean"), py::arg("std"),
      "features * std + mean in float32, as motion-norm --denormalize. features [N, D], mean and "
      "std [D].");
  m.def(
      "load_stats",
      [](const py::handle& mean_path, const py::handle& std_path) {
        const std::string mp = path_str(mean_path), sp = path_str(std_path);
        require_exists(mp);
        require_exists(sp);
        auto n = motion::Normalizer::load(mp, sp);
        return py::make_tuple(to_numpy(std::move(n.mean)), to_numpy(std::move(n.std)));
      },
      py::arg("mean_path"), py::arg("std_path"),
      "Reads Mean.npy and Std.npy: (mean [D], std [D]) float32, checked.");
}

}  // namespace bipo_py

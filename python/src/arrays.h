// NumPy <-> motion::Array conversion for the bindings. Inputs are checked here (dtype, C order)
// and copied once into the library's owning arrays; outputs hand the library's buffer to NumPy
// without a copy (the array owns it through a capsule).
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cstring>
#include <string>
#include <utility>

#include "motion/core/array.h"
#include "motion/core/error.h"

namespace bipo_py {

namespace py = pybind11;

// "float32", "float64" or the NumPy dtype's own name.
std::string dtype_str(const py::array& a);
bool is_f32(const py::array& a);
bool is_f64(const py::array& a);
// Throws motion::Error("<what>: expected a float32 or float64 array, got int64") unless `a` is a
// float32 or float64 ndarray.
void require_float(const py::array& a, const std::string& what);
// Accepts any object NumPy can turn into an array (lists too); not a copy for ndarrays.
py::array as_array(const py::handle& obj);

// A C-ordered copy of `a` as T (float32 <-> float64 converted; other dtypes throw).
template <typename T>
motion::Array<T> to_array(const py::array& a, const std::string& what) {
  require_float(a, what);
  const auto c = py::array_t<T, py::array::c_style | py::array::forcecast>::ensure(a);
  if (!c) throw motion::Error(what + ": cannot read the array");
  motion::Shape shape(c.shape(), c.shape() + c.ndim());
  motion::Array<T> out(std::move(shape));
  if (out.numel() > 0)
    std::memcpy(out.ptr(), c.data(), sizeof(T) * static_cast<size_t>(out.numel()));
  return out;
}

// Moves `a` into a NumPy array of the same shape (no copy of the data).
template <typename T>
py::array to_numpy(motion::Array<T>&& a) {
  auto* held = new motion::Array<T>(std::move(a));
  py::capsule owner(held, [](void* p) { delete static_cast<motion::Array<T>*>(p); });
  std::vector<py::ssize_t> shape(held->shape.begin(), held->shape.end());
  return py::array_t<T>(shape, held->ptr(), owner);
}

// A record payload (any dtype) as a NumPy array (copied: the record keeps its bytes).
py::array npy_to_numpy(const motion::NpyArray& a);
// A NumPy array (bool, integer or float; made C-ordered) as a record payload.
motion::NpyArray numpy_to_npy(const py::array& a, const std::string& what);

}  // namespace bipo_py

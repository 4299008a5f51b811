#include "arrays.h"

#include <cstring>

namespace bipo_py {

std::string dtype_str(const py::array& a) { return py::str(a.dtype().attr("name")); }

bool is_f32(const py::array& a) {
  return a.dtype().is(py::dtype::of<float>()) || (a.dtype().kind() == 'f' && a.itemsize() == 4);
}
bool is_f64(const py::array& a) { return a.dtype().kind() == 'f' && a.itemsize() == 8; }

void require_float(const py::array& a, const std::string& what) {
  if (!is_f32(a) && !is_f64(a))
    throw motion::Error(what + ": expected a float32 or float64 array, got " + dtype_str(a));
}

py::array as_array(const py::handle& obj) {
  if (py::isinstance<py::array>(obj)) return py::reinterpret_borrow<py::array>(obj);
  return py::module_::import("numpy").attr("asarray")(obj);
}

py::array npy_to_numpy(const motion::NpyArray& a) {
  std::vector<py::ssize_t> shape(a.shape.begin(), a.shape.end());
  py::dtype dt(motion::dtype_descr(a.dtype));
  py::array out(dt, shape);
  if (!a.bytes.empty()) std::memcpy(out.mutable_data(), a.bytes.data(), a.bytes.size());
  return out;
}

motion::NpyArray numpy_to_npy(const py::array& in, const std::string& what) {
  motion::DType dt;
  const char kind = in.dtype().kind();
  if (!motion::dtype_from_numpy(kind, static_cast<int>(in.itemsize()), dt))
    throw motion::Error(what + ": unsupported dtype " + dtype_str(in));
  // C order and little-endian, as the record payload holds them.
  py::array c = py::module_::import("numpy").attr("ascontiguousarray")(
      in, in.dtype().attr("newbyteorder")("<"));
  motion::NpyArray out;
  out.dtype = dt;
  out.shape.assign(c.shape(), c.shape() + c.ndim());
  out.bytes.resize(static_cast<size_t>(c.nbytes()));
  if (!out.bytes.empty()) std::memcpy(out.bytes.data(), c.data(), out.bytes.size());
  return out;
}

}  // namespace bipo_py

// A minimal owning n-d array: a shape plus contiguous row-major (C order) data, and its
// dtype-tagged byte form (NpyArray).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace motion {

using Shape = std::vector<int64_t>;

// Formats a shape as "(T, 22, 3)".
std::string shape_str(const Shape& shape);
// Product of the dims; 1 for a 0-d shape.
int64_t shape_numel(const Shape& shape);

template <typename T>
struct Array {
  Shape shape;
  std::vector<T> data;  // row-major, data.size() == shape_numel(shape)

  Array() = default;
  explicit Array(Shape s) : shape(std::move(s)), data(static_cast<size_t>(shape_numel(shape))) {}
  Array(Shape s, std::vector<T> d) : shape(std::move(s)), data(std::move(d)) {}

  int64_t numel() const { return static_cast<int64_t>(data.size()); }
  int64_t dim(size_t i) const { return shape.at(i); }
  size_t ndim() const { return shape.size(); }
  T* ptr() { return data.data(); }
  const T* ptr() const { return data.data(); }
};

using FloatArray = Array<float>;
using DoubleArray = Array<double>;
using IntArray = Array<int64_t>;

enum class DType : uint8_t { kBool, kI8, kU8, kI16, kU16, kI32, kU32, kI64, kU64, kF16, kF32, kF64 };

size_t dtype_size(DType t);
// NumPy's name: "float32", "int64", ...
const char* dtype_name(DType t);
// The .npy descr: "<f4", "|u1", ...
std::string dtype_descr(DType t);

template <typename T>
DType dtype_of();
// The dtype of NumPy kind letter `kind` ('b', 'i', 'u', 'f') and item size in bytes, if any.
bool dtype_from_numpy(char kind, int size, DType& out);

// An array with a runtime dtype: dtype, shape and little-endian C-order bytes (what a .npy
// file holds, and a record's payload; motion/io/npy.h reads and writes them).
struct NpyArray {
  DType dtype = DType::kF32;
  Shape shape;
  std::vector<uint8_t> bytes;

  int64_t numel() const { return shape_numel(shape); }

  // Converts element-wise to T (any numeric dtype; float16 included).
  template <typename T>
  Array<T> to() const;
};

// A typed copy of `a` (float32, float64, int64, int32 or uint8). Throws motion::Error when the
// data does not fill the shape.
template <typename T>
NpyArray make_npy(const Array<T>& a);


}  // namespace motion

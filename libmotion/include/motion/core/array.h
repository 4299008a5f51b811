// A minimal owning n-d array: a shape plus contiguous row-major (C order) data.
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

}  // namespace motion

#include "motion/core/array.h"

#include <fmt/format.h>

#include <cmath>
#include <cstring>
#include <limits>

#include "motion/core/error.h"

namespace motion {
namespace {

struct DTypeInfo {
  DType type;
  char kind;  // numpy kind: b, i, u, f
  int size;
  const char* name;
};

constexpr DTypeInfo kDTypes[] = {
    {DType::kBool, 'b', 1, "bool"},     {DType::kI8, 'i', 1, "int8"},
    {DType::kU8, 'u', 1, "uint8"},      {DType::kI16, 'i', 2, "int16"},
    {DType::kU16, 'u', 2, "uint16"},    {DType::kI32, 'i', 4, "int32"},
    {DType::kU32, 'u', 4, "uint32"},    {DType::kI64, 'i', 8, "int64"},
    {DType::kU64, 'u', 8, "uint64"},    {DType::kF16, 'f', 2, "float16"},
    {DType::kF32, 'f', 4, "float32"},   {DType::kF64, 'f', 8, "float64"},
};

const DTypeInfo& info(DType t) { return kDTypes[static_cast<int>(t)]; }

float half_to_float(uint16_t h) {
  const uint32_t sign = (h >> 15) & 1, exp = (h >> 10) & 0x1f, mant = h & 0x3ff;
  float v;
  if (exp == 0) v = std::ldexp(static_cast<float>(mant), -24);
  else if (exp == 31) v = mant ? std::numeric_limits<float>::quiet_NaN() : std::numeric_limits<float>::infinity();
  else v = std::ldexp(static_cast<float>(mant | 0x400), static_cast<int>(exp) - 25);
  return sign ? -v : v;
}

template <typename Src, typename T>
void convert(const uint8_t* src, T* dst, int64_t n) {
  for (int64_t i = 0; i < n; ++i) {
    Src v;
    std::memcpy(&v, src + i * sizeof(Src), sizeof(Src));
    dst[i] = static_cast<T>(v);
  }
}

}  // namespace

bool dtype_from_numpy(char kind, int size, DType& out) {
  for (const auto& d : kDTypes)
    if (d.kind == kind && d.size == size) {
      out = d.type;
      return true;
    }
  return false;
}

size_t dtype_size(DType t) { return static_cast<size_t>(info(t).size); }
const char* dtype_name(DType t) { return info(t).name; }
std::string dtype_descr(DType t) {
  const auto& d = info(t);
  return fmt::format("{}{}{}", d.size == 1 ? '|' : '<', d.kind, d.size);
}

template <> DType dtype_of<bool>() { return DType::kBool; }
template <> DType dtype_of<int8_t>() { return DType::kI8; }
template <> DType dtype_of<uint8_t>() { return DType::kU8; }
template <> DType dtype_of<int16_t>() { return DType::kI16; }
template <> DType dtype_of<uint16_t>() { return DType::kU16; }
template <> DType dtype_of<int32_t>() { return DType::kI32; }
template <> DType dtype_of<uint32_t>() { return DType::kU32; }
template <> DType dtype_of<int64_t>() { return DType::kI64; }
template <> DType dtype_of<uint64_t>() { return DType::kU64; }
template <> DType dtype_of<float>() { return DType::kF32; }
template <> DType dtype_of<double>() { return DType::kF64; }

template <typename T>
Array<T> NpyArray::to() const {
  Array<T> out(shape);
  const int64_t n = numel();
  const uint8_t* p = bytes.data();
  switch (dtype) {
    case DType::kBool: convert<uint8_t>(p, out.ptr(), n); break;
    case DType::kI8: convert<int8_t>(p, out.ptr(), n); break;
    case DType::kU8: convert<uint8_t>(p, out.ptr(), n); break;
    case DType::kI16: convert<int16_t>(p, out.ptr(), n); break;
    case DType::kU16: convert<uint16_t>(p, out.ptr(), n); break;
    case DType::kI32: convert<int32_t>(p, out.ptr(), n); break;
    case DType::kU32: convert<uint32_t>(p, out.ptr(), n); break;
    case DType::kI64: convert<int64_t>(p, out.ptr(), n); break;
    case DType::kU64: convert<uint64_t>(p, out.ptr(), n); break;
    case DType::kF16:
      for (int64_t i = 0; i < n; ++i) {
        uint16_t h;
        std::memcpy(&h, p + 2 * i, 2);
        out.data[static_cast<size_t>(i)] = static_cast<T>(half_to_float(h));
      }
      break;
    case DType::kF32: convert<float>(p, out.ptr(), n); break;
    case DType::kF64: convert<double>(p, out.ptr(), n); break;
  }
  return out;
}

template Array<float> NpyArray::to<float>() const;
template Array<double> NpyArray::to<double>() const;
template Array<int64_t> NpyArray::to<int64_t>() const;
template Array<int32_t> NpyArray::to<int32_t>() const;
template Array<uint8_t> NpyArray::to<uint8_t>() const;

template <typename T>
NpyArray make_npy(const Array<T>& a) {
  if (a.numel() != shape_numel(a.shape))
    throw Error(fmt::format("make_npy: shape {} needs {} values, array has {}", shape_str(a.shape),
                            shape_numel(a.shape), a.numel()));
  NpyArray n;
  n.dtype = dtype_of<T>();
  n.shape = a.shape;
  n.bytes.resize(a.data.size() * sizeof(T));
  if (!a.data.empty()) std::memcpy(n.bytes.data(), a.data.data(), n.bytes.size());
  return n;
}

template NpyArray make_npy(const Array<float>&);
template NpyArray make_npy(const Array<double>&);
template NpyArray make_npy(const Array<int64_t>&);
template NpyArray make_npy(const Array<int32_t>&);
template NpyArray make_npy(const Array<uint8_t>&);

}  // namespace motion

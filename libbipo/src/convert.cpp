#include "bipo/convert.h"

#include <fmt/format.h>

#include <cstring>

#include "bipo/error.h"

namespace bipo {
namespace {

template <typename T>
torch::Tensor copy_in(const motion::Array<T>& a, torch::ScalarType st) {
  auto t = torch::empty(a.shape, torch::TensorOptions().dtype(st));
  if (a.numel()) std::memcpy(t.data_ptr(), a.ptr(), a.data.size() * sizeof(T));
  return t;
}

template <typename T>
motion::Array<T> copy_out(const torch::Tensor& t0, torch::ScalarType st) {
  const auto t = t0.detach().to(torch::kCPU, st).contiguous();
  motion::Array<T> a(t.sizes().vec());
  if (a.numel()) std::memcpy(a.ptr(), t.data_ptr(), a.data.size() * sizeof(T));
  return a;
}

}  // namespace

torch::Tensor to_tensor(const motion::FloatArray& a) { return copy_in(a, torch::kFloat32); }
torch::Tensor to_tensor(const motion::Array<int32_t>& a) { return copy_in(a, torch::kInt32); }
torch::Tensor to_tensor(const motion::IntArray& a) { return copy_in(a, torch::kInt64); }

torch::Tensor to_tensor(const motion::NpyArray& a) {
  using motion::DType;
  torch::ScalarType st;
  switch (a.dtype) {
    case DType::kBool: st = torch::kBool; break;
    case DType::kI8: st = torch::kInt8; break;
    case DType::kU8: st = torch::kUInt8; break;
    case DType::kI16: st = torch::kInt16; break;
    case DType::kI32: st = torch::kInt32; break;
    case DType::kI64: st = torch::kInt64; break;
    case DType::kF16: st = torch::kFloat16; break;
    case DType::kF32: st = torch::kFloat32; break;
    case DType::kF64: st = torch::kFloat64; break;
    default: throw Error(fmt::format("no tensor dtype for npy dtype {}", motion::dtype_name(a.dtype)));
  }
  auto t = torch::empty(a.shape, torch::TensorOptions().dtype(st));
  if (static_cast<size_t>(t.numel() * t.element_size()) != a.bytes.size())
    throw Error(fmt::format("npy array of {} bytes does not match its shape", a.bytes.size()));
  if (!a.bytes.empty()) std::memcpy(t.data_ptr(), a.bytes.data(), a.bytes.size());
  return t;
}

motion::FloatArray to_float_array(const torch::Tensor& t) { return copy_out<float>(t, torch::kFloat32); }
motion::Array<int32_t> to_int32_array(const torch::Tensor& t) { return copy_out<int32_t>(t, torch::kInt32); }

}  // namespace bipo

// Copies between motion::Array (libmotion, no torch) and CPU tensors.
#pragma once

#include <torch/torch.h>

#include "motion/core/array.h"
#include "motion/io/npy.h"

namespace bipo {

torch::Tensor to_tensor(const motion::FloatArray& a);         // float32, same shape
torch::Tensor to_tensor(const motion::Array<int32_t>& a);     // int32
torch::Tensor to_tensor(const motion::IntArray& a);           // int64
torch::Tensor to_tensor(const motion::NpyArray& a);           // f32/f64/i32/i64/bool/u8...
motion::FloatArray to_float_array(const torch::Tensor& t);    // any float dtype, any device
motion::Array<int32_t> to_int32_array(const torch::Tensor& t);

}  // namespace bipo

// Device selection and torch thread setup shared by the torch apps.
#pragma once

#include <torch/torch.h>

#include <string>

namespace bipo {

// "cpu", "cuda" or "cuda:N". Throws bipo::Error when CUDA is asked for but this LibTorch build
// has none or no GPU is visible, or on an unknown name.
torch::Device parse_device(const std::string& name);

// Sets torch's intra-op threads (n <= 0: leave torch's default). Returns the count in effect.
int set_torch_threads(int n);

}  // namespace bipo

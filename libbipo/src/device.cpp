#include "bipo/device.h"

#include <fmt/format.h>

#include "bipo/error.h"

namespace bipo {

torch::Device parse_device(const std::string& name) {
  if (name == "cpu") return torch::kCPU;
  if (name == "auto") return torch::cuda::is_available() ? torch::Device(torch::kCUDA) : torch::Device(torch::kCPU);
  if (name == "cuda" || name.rfind("cuda:", 0) == 0) {
    if (!torch::cuda::is_available())
      throw Error(fmt::format("--device {}: CUDA is not available (this LibTorch build has no CUDA "
                              "support or no GPU is visible); use --device cpu",
                              name));
    int index = 0;
    if (name.size() > 5) {
      try {
        size_t used = 0;
        index = std::stoi(name.substr(5), &used);
        if (used != name.size() - 5) throw std::invalid_argument("trailing");
      } catch (const std::exception&) {
        throw Error(fmt::format("--device {}: expected cuda:<index>", name));
      }
    }
    if (index < 0 || index >= static_cast<int>(torch::cuda::device_count()))
      throw Error(fmt::format("--device {}: only {} CUDA device(s)", name, torch::cuda::device_count()));
    return torch::Device(torch::kCUDA, static_cast<c10::DeviceIndex>(index));
  }
  throw Error(fmt::format("bad device '{}' (expected cpu, cuda, cuda:N or auto)", name));
}

int set_torch_threads(int n) {
  if (n > 0) torch::set_num_threads(n);
  return torch::get_num_threads();
}

}  // namespace bipo

#include "bipo/version.h"

#include <fmt/format.h>
#include <torch/torch.h>

namespace bipo {

std::string build_info() {
  return fmt::format("libbipo (torch {}.{}.{}, {} intra-op threads, CUDA {})", TORCH_VERSION_MAJOR,
                     TORCH_VERSION_MINOR, TORCH_VERSION_PATCH, at::get_num_threads(),
                     torch::cuda::is_available() ? "available" : "not available");
}

}  // namespace bipo

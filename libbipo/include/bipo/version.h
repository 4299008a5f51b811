// libbipo version and build information.
#pragma once

#include <string>

namespace bipo {

// "bipo <version> (torch <version>, <threads> threads, CUDA yes/no)".
std::string build_info();

}  // namespace bipo

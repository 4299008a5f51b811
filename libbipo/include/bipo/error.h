// The one exception type of libbipo.
#pragma once

#include <stdexcept>
#include <string>

namespace bipo {

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

}  // namespace bipo

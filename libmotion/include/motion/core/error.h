// The one exception type of libmotion.
#pragma once

#include <stdexcept>
#include <string>

namespace motion {

// Thrown by every libmotion function on bad input or I/O failure. Messages name the thing
// (file, record, field) and quote the expected and the actual value.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

// Re-throws `e` with `context` prepended ("context: original message").
[[noreturn]] void rethrow_with_context(const std::string& context, const std::exception& e);

}  // namespace motion

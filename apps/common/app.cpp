#include "app.h"

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <cstdio>
#include <exception>

namespace app {

int run(const std::string& tool, const std::function<int()>& body) {
  try {
    return body();
  } catch (const CLI::Error& e) {
    if (e.get_exit_code() == 0) return 0;
    fmt::print(stderr, "{}: error: {}\n", tool, e.what());
    return 2;
  } catch (const std::exception& e) {
    fmt::print(stderr, "{}: error: {}\n", tool, e.what());
    return 1;
  }
}

}  // namespace app

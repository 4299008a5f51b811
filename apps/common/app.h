// The shared main() wrapper of every motion-* tool.
#pragma once

#include <functional>
#include <string>

namespace app {

// Runs `body`, catching every exception: prints "<tool>: error: <message>" on stderr and
// returns 1 (2 for command-line errors). CLI11 parse errors print CLI11's own message.
int run(const std::string& tool, const std::function<int()>& body);

}  // namespace app

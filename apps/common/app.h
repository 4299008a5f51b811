// The shared main() plumbing of every motion-* tool: the CLI with its common flags, error
// handling, logging to stderr and the progress bar.
#pragma once

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <string>

namespace app {

// Thrown by parse() after --help or --version has been printed; run() returns `code`.
struct Exit {
  int code = 0;
};

// Runs `body`, catching every exception: prints one line "<tool>: error: <message>" on stderr
// and returns 1 (2 for command-line errors, with " (see --help)" appended).
int run(const std::string& tool, const std::function<int()>& body);

// A CLI for `tool` with its one-line description, a runnable example shown at the end of
// --help, and --version. Every app builds its CLI with this.
std::unique_ptr<CLI::App> make_cli(const std::string& tool, const std::string& description,
                                   const std::string& example);
// Parses argv; --help / --version print and throw app::Exit{0}; bad flags throw CLI::ParseError.
void parse(CLI::App& cli, int argc, char** argv);

// ---- logging: stderr, filtered by --log-level ----
enum class LogLevel { kQuiet = 0, kError = 1, kWarn = 2, kInfo = 3, kDebug = 4 };
LogLevel log_level();
void set_log_level(LogLevel level);
const std::string& tool_name();  // the tool given to make_cli()

void log_line(LogLevel level, const std::string& msg);  // "<tool>: warning: msg" etc.
template <typename... Args>
void warn(fmt::format_string<Args...> f, Args&&... args) {
  if (log_level() >= LogLevel::kWarn) log_line(LogLevel::kWarn, fmt::format(f, std::forward<Args>(args)...));
}
template <typename... Args>
void info(fmt::format_string<Args...> f, Args&&... args) {
  if (log_level() >= LogLevel::kInfo) log_line(LogLevel::kInfo, fmt::format(f, std::forward<Args>(args)...));
}
template <typename... Args>
void debug(fmt::format_string<Args...> f, Args&&... args) {
  if (log_level() >= LogLevel::kDebug) log_line(LogLevel::kDebug, fmt::format(f, std::forward<Args>(args)...));
}

}  // namespace app

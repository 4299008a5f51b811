#include "app.h"

#include <csignal>
#include <cstdio>
#include <exception>

namespace app {
namespace {
LogLevel g_level = LogLevel::kInfo;
std::string g_tool = "motion";

// Messages stay on one line: a multi-line what() would break `<tool>: error:` parsing.
std::string one_line(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r')) s.pop_back();
  for (auto& c : s)
    if (c == '\n' || c == '\r') c = ' ';
  return s;
}
}  // namespace

LogLevel log_level() { return g_level; }
void set_log_level(LogLevel level) { g_level = level; }
const std::string& tool_name() { return g_tool; }

void log_line(LogLevel level, const std::string& msg) {
  const char* tag = level == LogLevel::kError  ? "error: "
                    : level == LogLevel::kWarn ? "warning: "
                    : level == LogLevel::kDebug ? "debug: "
                                                : "";
  fmt::print(stderr, "{}: {}{}\n", g_tool, tag, one_line(msg));
}

int run(const std::string& tool, const std::function<int()>& body) {
  g_tool = tool;
  // Past `ulimit -f`, a write fails with EFBIG (one clear line, the temporary file removed)
  // instead of SIGXFSZ killing the tool mid-write. SIGPIPE gets its default back even where the
  // parent ignored it (some CI runners, Python's os.system): a closed pipe downstream ends the
  // tool quietly with status 141, as `head` expects.
  std::signal(SIGXFSZ, SIG_IGN);
  std::signal(SIGPIPE, SIG_DFL);
  try {
    return body();
  } catch (const Exit& e) {
    return e.code;
  } catch (const CLI::Error& e) {
    if (e.get_exit_code() == 0) return 0;
    fmt::print(stderr, "{}: error: {} (see --help)\n", tool, one_line(e.what()));
    return 2;
  } catch (const std::exception& e) {
    fmt::print(stderr, "{}: error: {}\n", tool, one_line(e.what()));
    return 1;
  }
}

std::unique_ptr<CLI::App> make_cli(const std::string& tool, const std::string& description,
                                   const std::string& example) {
  g_tool = tool;
  auto cli = std::make_unique<CLI::App>(description, tool);
  cli->footer("Example:\n  " + example + "\n\nbipo-motion " BIPO_VERSION
              ". Record streams: docs/record-stream.md");
  cli->set_version_flag("--version", tool + " (bipo-motion) " BIPO_VERSION,
                        "Print the version and exit");
  cli->option_defaults()->always_capture_default();
  return cli;
}

void parse(CLI::App& cli, int argc, char** argv) {
  try {
    cli.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    throw Exit{cli.exit(e)};
  } catch (const CLI::CallForAllHelp& e) {
    throw Exit{cli.exit(e)};
  } catch (const CLI::CallForVersion& e) {
    throw Exit{cli.exit(e)};
  }
}

}  // namespace app

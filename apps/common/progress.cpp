#include "progress.h"

#include <fmt/format.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>

#include "app.h"

namespace app {
namespace {
std::string hms(double s) {
  const auto t = static_cast<int64_t>(s + 0.5);
  if (t >= 3600) return fmt::format("{}:{:02}:{:02}", t / 3600, t / 60 % 60, t % 60);
  return fmt::format("{}:{:02}", t / 60, t % 60);
}
}  // namespace

Progress::Progress(std::string label, int64_t total, std::string unit)
    : label_(std::move(label)), unit_(std::move(unit)), total_(total) {
  enabled_ = log_level() >= LogLevel::kInfo && isatty(STDERR_FILENO);
  start_ = last_ = std::chrono::steady_clock::now();
}

Progress::~Progress() { finish(); }

std::string Progress::format_line(const std::string& label, int64_t done, int64_t total,
                                  double elapsed_s, const std::string& unit, int width) {
  const double rate = elapsed_s > 0 ? done / elapsed_s : 0.0;
  if (total < 0) return fmt::format("{}  {} {}  {:.1f}/s", label, done, unit, rate);
  const double frac = total > 0 ? std::min(1.0, static_cast<double>(done) / total) : 1.0;
  const int filled = static_cast<int>(frac * width);
  const std::string eta = rate > 0 ? hms((total - done) / rate) : "?";
  return fmt::format("{}  [{}{}] {}/{} {} {:3.0f}%  {:.1f}/s  ETA {}", label,
                     std::string(filled, '#'), std::string(width - filled, '.'), done, total,
                     unit, 100 * frac, rate, eta);
}

void Progress::tick(int64_t n) {
  done_ += n;
  if (enabled_) draw(false);
}

void Progress::draw(bool force) {
  const auto now = std::chrono::steady_clock::now();
  if (!force && now - last_ < std::chrono::milliseconds(100)) return;
  last_ = now;
  const double el = std::chrono::duration<double>(now - start_).count();
  fmt::print(stderr, "\r{}\x1b[K", format_line(label_, done_, total_, el, unit_, 30));
  std::fflush(stderr);
  drawn_ = true;
}

void Progress::finish() {
  if (drawn_) {
    fmt::print(stderr, "\r\x1b[K");
    std::fflush(stderr);
    drawn_ = false;
  }
  enabled_ = false;
}

StatusLine::StatusLine() : tty_(isatty(STDERR_FILENO) && log_level() >= LogLevel::kInfo) {}

StatusLine::~StatusLine() {
  if (drawn_) fmt::print(stderr, "\n");
}

void StatusLine::message(const std::string& msg) {
  if (drawn_) fmt::print(stderr, "\n");
  drawn_ = false;
  info("{}", msg);
}

void StatusLine::draw(const std::string& line, bool log_it) {
  if (tty_) {
    fmt::print(stderr, "\r{} ", line);
    drawn_ = true;
  } else if (log_it) {
    info("{}", line);
  }
}

}  // namespace app

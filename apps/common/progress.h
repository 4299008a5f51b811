// A stderr progress bar with rate and ETA for long jobs. Silent unless stderr is a terminal and
// the log level is info or more, so logs and pipes stay clean.
#pragma once

#include <chrono>
#include <cstdint>
#include <string>

namespace app {

class Progress {
 public:
  // total < 0: unknown (shows a count and a rate, no bar).
  Progress(std::string label, int64_t total, std::string unit = "records");
  ~Progress();
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  void tick(int64_t n = 1);
  void finish();  // clears the line
  bool enabled() const { return enabled_; }

  // The line that would be drawn (tests).
  static std::string format_line(const std::string& label, int64_t done, int64_t total,
                                 double elapsed_s, const std::string& unit, int width);

 private:
  void draw(bool force);
  std::string label_, unit_;
  int64_t total_, done_ = 0;
  bool enabled_ = false, drawn_ = false;
  std::chrono::steady_clock::time_point start_, last_;
};

// The status line of a long loop (the trainers): on a terminal one line redrawn in place, with
// messages printed below it; elsewhere both as info lines, so that logs stay readable.
class StatusLine {
 public:
  StatusLine();
  ~StatusLine();  // ends a drawn line
  StatusLine(const StatusLine&) = delete;
  StatusLine& operator=(const StatusLine&) = delete;
  void message(const std::string& msg);  // an info line
  // Redraws the line on a terminal; elsewhere logs it when `log_it`.
  void draw(const std::string& line, bool log_it = true);

 private:
  bool tty_ = false, drawn_ = false;
};

}  // namespace app

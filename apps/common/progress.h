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

}  // namespace app

#include "motion/render/plot.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "motion/core/error.h"
#include "motion/io/file.h"

namespace motion {

namespace {

// Distinct colours (BGR), the first ones the most distinguishable.
const cv::Scalar kPalette[] = {{180, 119, 31}, {14, 127, 255}, {44, 160, 44}, {40, 39, 214},
                               {189, 103, 148}, {75, 86, 140}, {194, 119, 227}, {34, 189, 188}};

constexpr double kFont = 0.42;  // the scale of every label but the title

std::string tick_label(double v, double step) {
  if (v == 0) return "0";
  const double a = std::fabs(v);
  if (a >= 1e5 || a < 1e-3) return fmt::format("{:.3g}", v);
  const int decimals = std::max(0, static_cast<int>(std::ceil(-std::log10(step) - 1e-9)));
  return fmt::format("{:.{}f}", v, std::min(decimals, 6));
}

}  // namespace

std::vector<double> nice_ticks(double lo, double hi, int target) {
  if (!(lo < hi) || !std::isfinite(lo) || !std::isfinite(hi)) throw Error("nice_ticks: expected finite lo < hi");
  target = std::max(target, 2);
  const double raw = (hi - lo) / target;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = mag;
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * mag >= raw) {
      step = m * mag;
      break;
    }
  std::vector<double> ticks;
  for (double k = std::ceil(lo / step - 1e-9); k * step <= hi + step * 1e-9; k += 1) {
    const double v = k * step;
    ticks.push_back(std::fabs(v) < step * 1e-9 ? 0.0 : v);
  }
  return ticks;
}

std::vector<uint8_t> plot_png(const std::vector<PlotSeries>& series, const PlotOptions& o) {
  if (o.width < 200 || o.height < 200)
    throw Error(fmt::format("plot: the image must be at least 200 x 200 pixels, got {} x {}", o.width, o.height));
  if (o.markers != "auto" && o.markers != "on" && o.markers != "off")
    throw Error(fmt::format("plot: markers must be auto, on or off, got '{}'", o.markers));
  // The data range, over the points that are drawn.
  double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
  for (const auto& s : series) {
    if (s.x.size() != s.y.size())
      throw Error(fmt::format("plot: series '{}' has {} x and {} y values", s.label, s.x.size(), s.y.size()));
    for (size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      if (o.log_y && s.y[i] <= 0)
        throw Error(fmt::format("plot: series '{}' has y = {} at x = {}, which a log axis cannot show (drop --log-y)",
                                s.label, s.y[i], s.x[i]));
      const double y = o.log_y ? std::log10(s.y[i]) : s.y[i];
      x0 = std::min(x0, s.x[i]), x1 = std::max(x1, s.x[i]);
      y0 = std::min(y0, y), y1 = std::max(y1, y);
    }
  }
  if (!(x0 <= x1)) throw Error("plot: no series has a finite point to draw");
  if (x1 - x0 <= 0) x0 -= 0.5, x1 += 0.5;
  if (y1 - y0 <= 0) {
    const double pad = o.log_y ? 0.5 : std::max(std::fabs(y0) * 0.05, 0.5);
    y0 -= pad, y1 += pad;
  } else {
    const double pad = (y1 - y0) * 0.04;
    y0 -= pad, y1 += pad;
  }
  const int W = o.width, H = o.height;
  const int L = 78, R = 24, T = o.title.empty() ? 20 : 44, B = o.x_label.empty() ? 40 : 60;
  const int pw = W - L - R, ph = H - T - B;
  if (pw < 40 || ph < 40) throw Error(fmt::format("plot: {} x {} pixels leave no room for the axes", W, H));
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  auto px = [&](double x) { return L + static_cast<int>(std::lround((x - x0) / (x1 - x0) * pw)); };
  auto py = [&](double y) { return T + ph - static_cast<int>(std::lround((y - y0) / (y1 - y0) * ph)); };
  const cv::Scalar black(0, 0, 0), grid(225, 225, 225);
  const int font = cv::FONT_HERSHEY_SIMPLEX;
  auto text = [&](const std::string& s, cv::Point at, cv::Scalar c, double scale = kFont) {
    cv::putText(img, s, at, font, scale, c, 1, cv::LINE_AA);
  };
  auto text_width = [&](const std::string& s, double scale = kFont) {
    int base = 0;
    return cv::getTextSize(s, font, scale, 1, &base).width;
  };
  // Grid and tick labels.
  const auto xt = nice_ticks(x0, x1, std::max(2, pw / 110));
  const double xstep = xt.size() > 1 ? xt[1] - xt[0] : x1 - x0;
  for (double v : xt) {
    if (v < x0 || v > x1) continue;
    cv::line(img, {px(v), T}, {px(v), T + ph}, grid, 1);
    const auto s = tick_label(v, xstep);
    text(s, {px(v) - text_width(s) / 2, T + ph + 16}, black);
  }
  if (o.log_y) {
    for (double d = std::floor(y0); d <= std::ceil(y1); d += 1) {
      for (double m : {1.0, 2.0, 5.0}) {
        const double v = d + std::log10(m);
        if (v < y0 || v > y1) continue;
        if (m != 1.0 && y1 - y0 > 3) continue;  // many decades: decades only
        cv::line(img, {L, py(v)}, {L + pw, py(v)}, grid, 1);
        const auto s = fmt::format("{:g}", std::pow(10.0, v));
        text(s, {L - 6 - text_width(s), py(v) + 4}, black);
      }
    }
  } else {
    const auto yt = nice_ticks(y0, y1, std::max(2, ph / 70));
    const double ystep = yt.size() > 1 ? yt[1] - yt[0] : y1 - y0;
    for (double v : yt) {
      if (v < y0 || v > y1) continue;
      cv::line(img, {L, py(v)}, {L + pw, py(v)}, grid, 1);
      const auto s = tick_label(v, ystep);
      text(s, {L - 6 - text_width(s), py(v) + 4}, black);
    }
  }
  cv::rectangle(img, {L, T}, {L + pw, T + ph}, black, 1);
  // The curves, clipped to the plot area.
  const cv::Rect area(L, T, pw + 1, ph + 1);
  for (size_t k = 0; k < series.size(); ++k) {
    const auto& s = series[k];
    const cv::Scalar c = kPalette[k % (sizeof(kPalette) / sizeof(kPalette[0]))];
    size_t n = 0;
    for (size_t i = 0; i < s.x.size(); ++i) n += std::isfinite(s.x[i]) && std::isfinite(s.y[i]);
    const bool marks = o.markers == "on" || (o.markers == "auto" && n <= 60);
    bool have_prev = false;
    cv::Point prev;
    for (size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      const cv::Point p(px(s.x[i]), py(o.log_y ? std::log10(s.y[i]) : s.y[i]));
      if (have_prev) {
        cv::Point a = prev, b = p;
        if (cv::clipLine(area, a, b)) cv::line(img, a, b, c, 2, cv::LINE_AA);
      }
      if (marks && area.contains(p)) cv::circle(img, p, 3, c, -1, cv::LINE_AA);
      prev = p;
      have_prev = true;
    }
  }
  // Legend: top right inside the plot area, on white.
  int lw = 0, entries = 0;
  for (const auto& s : series)
    if (!s.label.empty()) lw = std::max(lw, text_width(s.label)), ++entries;
  if (entries > 0) {
    const int lh = 18, bw = lw + 44, bh = entries * lh + 8;
    const cv::Point tl(L + pw - bw - 8, T + 8);
    cv::rectangle(img, tl, tl + cv::Point(bw, bh), cv::Scalar(255, 255, 255), -1);
    cv::rectangle(img, tl, tl + cv::Point(bw, bh), cv::Scalar(160, 160, 160), 1);
    int row = 0;
    for (size_t k = 0; k < series.size(); ++k) {
      if (series[k].label.empty()) continue;
      const cv::Scalar c = kPalette[k % (sizeof(kPalette) / sizeof(kPalette[0]))];
      const int y = tl.y + 4 + lh * row + lh / 2;
      cv::line(img, {tl.x + 8, y}, {tl.x + 30, y}, c, 2, cv::LINE_AA);
      text(series[k].label, {tl.x + 36, y + 5}, black);
      ++row;
    }
  }
  if (!o.title.empty()) text(o.title, {L + (pw - text_width(o.title, 0.55)) / 2, 28}, black, 0.55);
  if (!o.x_label.empty()) text(o.x_label, {L + (pw - text_width(o.x_label)) / 2, H - 16}, black);
  if (!o.y_label.empty()) {
    // Rotated: draw on a strip, then turn it.
    const int tw = text_width(o.y_label) + 8;
    cv::Mat strip(22, tw, CV_8UC3, cv::Scalar(255, 255, 255));
    cv::putText(strip, o.y_label, {4, 16}, font, kFont, black, 1, cv::LINE_AA);
    cv::Mat turned;
    cv::rotate(strip, turned, cv::ROTATE_90_COUNTERCLOCKWISE);
    const int y = std::max(0, T + (ph - turned.rows) / 2);
    const int h = std::min(turned.rows, H - y);
    turned(cv::Rect(0, 0, turned.cols, h)).copyTo(img(cv::Rect(4, y, turned.cols, h)));
  }
  std::vector<uint8_t> png;
  if (!cv::imencode(".png", img, png)) throw Error("plot: cannot encode the PNG");
  return png;
}

void write_plot_png(const std::string& path, const std::vector<PlotSeries>& series, const PlotOptions& options) {
  const auto png = plot_png(series, options);
  write_file_atomic(path, png.data(), png.size());
}

}  // namespace motion

// Line plots of numeric series as PNG: training curves (motion-plot, the ablation's validation
// curves). Part of motion_render (OpenCV).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace motion {

// One curve. Points whose x or y is not finite are left out, and the points on either side are
// joined: in a training log, NaN marks a row without that value (a validation column between
// evaluations). x need not be sorted: the points are joined in the order given.
struct PlotSeries {
  std::string label;  // in the legend; empty = no legend entry
  std::vector<double> x, y;
};

struct PlotOptions {
  int width = 960, height = 560;  // pixels, each at least 200
  std::string title, x_label, y_label;
  bool log_y = false;             // a log10 y axis: every y drawn must be > 0
  // Markers at the points: "auto" draws them for a series of at most 60 points, "on", "off".
  std::string markers = "auto";
};

// The plot as PNG bytes. Throws motion::Error when no series has a finite point, when a size is
// below 200, or (log_y) when a finite y is <= 0, naming the series and the point.
std::vector<uint8_t> plot_png(const std::vector<PlotSeries>& series, const PlotOptions& options);

// plot_png written to `path` through a temporary file ("-" = stdout).
void write_plot_png(const std::string& path, const std::vector<PlotSeries>& series, const PlotOptions& options);

// Axis ticks: "nice" values (1, 2 or 5 times a power of ten) covering [lo, hi], about `target`
// of them, in increasing order. lo < hi, both finite.
std::vector<double> nice_ticks(double lo, double hi, int target = 6);

}  // namespace motion

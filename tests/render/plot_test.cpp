#include "motion/render/plot.h"

#include <catch2/catch.hpp>
#include <cmath>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "motion/core/error.h"

using motion::PlotOptions;
using motion::PlotSeries;

namespace {

cv::Mat decode(const std::vector<uint8_t>& png) { return cv::imdecode(png, cv::IMREAD_COLOR); }

// Pixels within `tol` of the BGR colour.
int count_colour(const cv::Mat& img, cv::Vec3b c, int tol = 10) {
  int n = 0;
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) {
      const auto p = img.at<cv::Vec3b>(y, x);
      n += std::abs(p[0] - c[0]) <= tol && std::abs(p[1] - c[1]) <= tol && std::abs(p[2] - c[2]) <= tol;
    }
  return n;
}

// Columns (x pixels) where the colour appears.
std::vector<int> colour_columns(const cv::Mat& img, cv::Vec3b c, int tol = 10) {
  std::vector<int> xs;
  for (int x = 0; x < img.cols; ++x)
    for (int y = 0; y < img.rows; ++y) {
      const auto p = img.at<cv::Vec3b>(y, x);
      if (std::abs(p[0] - c[0]) <= tol && std::abs(p[1] - c[1]) <= tol && std::abs(p[2] - c[2]) <= tol) {
        xs.push_back(x);
        break;
      }
    }
  return xs;
}

const cv::Vec3b kFirst(180, 119, 31), kSecond(14, 127, 255);  // the palette's first two (BGR)

}  // namespace

TEST_CASE("plot: nice ticks cover the range in steps of 1, 2 or 5 times a power of ten", "[plot]") {
  for (auto [lo, hi] : std::vector<std::pair<double, double>>{
           {0, 1}, {1, 12000}, {-3.7, 2.2}, {0.0712, 0.0891}, {7.1, 9.9}, {1e-7, 3e-7}, {-500, -20}}) {
    const auto t = motion::nice_ticks(lo, hi, 6);
    REQUIRE(t.size() >= 2);
    CHECK(t.front() >= lo - 1e-12 * std::fabs(lo));
    CHECK(t.back() <= hi + 1e-12 * std::fabs(hi));
    const double step = t[1] - t[0];
    const double m = step / std::pow(10.0, std::floor(std::log10(step) + 1e-9));
    CHECK((std::fabs(m - 1) < 1e-6 || std::fabs(m - 2) < 1e-6 || std::fabs(m - 5) < 1e-6));
    CHECK(t.front() - step < lo);  // no tick left out at the low end
    CHECK(t.back() + step > hi);
    CHECK(t.size() <= 13);
  }
  CHECK_THROWS_AS(motion::nice_ticks(1, 1), motion::Error);
}

TEST_CASE("plot: two curves in their colours, of the requested size, joined across NaN rows", "[plot]") {
  PlotSeries a{"train", {}, {}}, b{"validation", {}, {}};
  for (int i = 1; i <= 1000; ++i) {
    a.x.push_back(i);
    a.y.push_back(5.0 / std::sqrt(i));
    b.x.push_back(i);
    b.y.push_back(i % 250 == 0 ? 6.0 / std::sqrt(i) : NAN);  // 4 points
  }
  PlotOptions o;
  o.width = 640, o.height = 400, o.title = "loss", o.x_label = "iteration", o.y_label = "loss";
  const cv::Mat img = decode(motion::plot_png({a, b}, o));
  REQUIRE(img.cols == 640);
  REQUIRE(img.rows == 400);
  CHECK(count_colour(img, kFirst) > 300);
  // The validation curve is a line from its first point to its last, not 4 dots: its colour is
  // in most columns between them.
  const auto xs = colour_columns(img, kSecond);
  REQUIRE(xs.size() > 2);
  const int span = xs.back() - xs.front();
  CHECK(span > 300);
  CHECK(static_cast<int>(xs.size()) > span * 8 / 10);
  // Log scale draws too, and the same data give the same bytes.
  o.log_y = true;
  CHECK(motion::plot_png({a, b}, o) == motion::plot_png({a, b}, o));
  CHECK(count_colour(decode(motion::plot_png({a, b}, o)), kFirst) > 300);
}

TEST_CASE("plot: a flat or single-point series still draws", "[plot]") {
  PlotSeries s{"one", {3}, {2}};
  const cv::Mat img = decode(motion::plot_png({s}, PlotOptions{}));
  CHECK(count_colour(img, kFirst) > 10);  // the marker and the legend line
  PlotSeries flat{"flat", {0, 1, 2}, {4, 4, 4}};
  CHECK(count_colour(decode(motion::plot_png({flat}, PlotOptions{})), kFirst) > 100);
}

TEST_CASE("plot: errors name the series and the value", "[plot]") {
  PlotOptions o;
  PlotSeries empty{"v", {1, 2}, {NAN, NAN}};
  CHECK_THROWS_WITH(motion::plot_png({empty}, o), "plot: no series has a finite point to draw");
  CHECK_THROWS_WITH(motion::plot_png({}, o), "plot: no series has a finite point to draw");
  PlotSeries neg{"loss", {1, 2}, {1.0, -0.5}};
  o.log_y = true;
  CHECK_THROWS_WITH(motion::plot_png({neg}, o),
                    "plot: series 'loss' has y = -0.5 at x = 2, which a log axis cannot show (drop --log-y)");
  o.log_y = false;
  PlotSeries ragged{"r", {1, 2, 3}, {1, 2}};
  CHECK_THROWS_WITH(motion::plot_png({ragged}, o), "plot: series 'r' has 3 x and 2 y values");
  o.width = 100;
  CHECK_THROWS_WITH(motion::plot_png({neg}, o), "plot: the image must be at least 200 x 200 pixels, got 100 x 560");
}

TEST_CASE("plot: write_plot_png leaves no file behind when it fails", "[plot]") {
  const auto dir = std::filesystem::temp_directory_path() / "bipo_plot_test";
  std::filesystem::create_directories(dir);
  const auto path = (dir / "p.png").string();
  std::filesystem::remove(path);
  CHECK_THROWS_AS(motion::write_plot_png(path, {PlotSeries{"v", {1}, {NAN}}}, PlotOptions{}), motion::Error);
  CHECK_FALSE(std::filesystem::exists(path));
  motion::write_plot_png(path, {PlotSeries{"v", {1, 2}, {1, 2}}}, PlotOptions{});
  CHECK(cv::imread(path).cols == 960);
  std::filesystem::remove_all(dir);
}

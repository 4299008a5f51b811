// motion-plot: columns of CSV tables (the training logs) as line plots in one PNG.
#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "common/app.h"
#include "common/args.h"
#include "motion/core/error.h"
#include "motion/io/csv.h"
#include "motion/render/plot.h"
#include "motion/render/render.h"

namespace {

// The legend name of a file: its folder for a log.csv (run folders are named after the run),
// else the file name without the extension.
std::string default_label(const std::string& path) {
  namespace fs = std::filesystem;
  const fs::path p(path);
  if (path == "-") return "stdin";
  const std::string stem = p.stem().string();
  if (stem == "log" || stem == "train") {
    const std::string dir = fs::absolute(p).parent_path().filename().string();
    if (!dir.empty()) return dir;
  }
  return stem;
}

// Trailing mean over the last `n` finite values (a NaN row stays NaN).
std::vector<double> smooth(const std::vector<double>& y, int n) {
  if (n <= 1) return y;
  std::vector<double> out(y.size(), NAN), window;
  double sum = 0;
  size_t head = 0;
  for (size_t i = 0; i < y.size(); ++i) {
    if (!std::isfinite(y[i])) continue;
    window.push_back(y[i]);
    sum += y[i];
    if (window.size() - head > static_cast<size_t>(n)) sum -= window[head++];
    out[i] = sum / static_cast<double>(window.size() - head);
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  return app::run("motion-plot", [&] {
    auto cli = app::make_cli(
        "motion-plot",
        "Draws columns of CSV tables as line plots in one PNG: one curve for every file and y column. "
        "The tables are the log.csv files of motion-train-vq, motion-train-bipo and motion-train-eval, or "
        "any CSV of numbers with a header line. Empty and 'nan' fields are left out and the points "
        "around them joined, so a validation column filled every 500 iterations is drawn through its own points. Curves are labelled by --label "
        "(one per file, in order), else by the run folder of a log.csv, else by the file name.",
        "motion-plot work/default/ablation/bipo_baseline_s1/log.csv work/default/ablation/bipo_ba_po_s1/log.csv -y val_ar \\\n"
        "      --label baseline --label '+BA +PO' --title 'validation loss' -o val.png");
    std::vector<std::string> files, ycols, labels;
    std::string output, xcol, title, x_label, y_label, size = "960x560", markers = "auto";
    bool log_y = false;
    int smooth_n = 1;
    cli->add_option("files", files, "CSV files ('-' = stdin, once)")->required()->type_name("CSV...");
    cli->add_option("-o,--output", output, "Output PNG ('-' = stdout)")->required()->type_name("PNG");
    cli->add_option("-y,--y", ycols, "Column(s) to draw; repeat or separate with commas")
        ->required()
        ->delimiter(',')
        ->type_name("COL");
    cli->add_option("-x,--x", xcol, "Column of the x axis (default: each file's first column)")->type_name("COL");
    cli->add_option("--label", labels, "Legend name of each file, in the order of the files")->type_name("NAME");
    cli->add_option("--title", title, "Title above the plot");
    cli->add_option("--x-label", x_label, "Name of the x axis (default: the x column)");
    cli->add_option("--y-label", y_label, "Name of the y axis (default: the y column when there is one)");
    cli->add_flag("--log-y", log_y, "Log-scale y axis (every value drawn must be > 0)");
    cli->add_option("--smooth", smooth_n, "Trailing mean over N points of each curve (1 = none)")
        ->check(app::positive())
        ->capture_default_str();
    cli->add_option("--size", size, "Image size WIDTHxHEIGHT")->capture_default_str();
    cli->add_option("--markers", markers, "Point markers: auto (curves of at most 60 points), on, off")
        ->check(CLI::IsMember({"auto", "on", "off"}))
        ->capture_default_str();
    app::add_log_level(*cli);
    app::parse(*cli, argc, argv);

    if (!labels.empty() && labels.size() != files.size())
      throw motion::Error(fmt::format("--label: {} labels for {} files (give one per file, or none)", labels.size(),
                                      files.size()));
    int stdin_uses = 0;
    for (const auto& f : files) stdin_uses += f == "-";
    if (stdin_uses > 1) throw motion::Error("'-' (stdin) can be read once");
    motion::PlotOptions opt;
    motion::parse_size(size, &opt.width, &opt.height);
    opt.title = title;
    opt.log_y = log_y;
    opt.markers = markers;
    std::vector<motion::PlotSeries> series;
    std::string first_x;
    for (size_t i = 0; i < files.size(); ++i) {
      const auto t = motion::read_csv_table(files[i]);
      if (t.names.empty()) throw motion::Error(fmt::format("{}: no columns", t.source));
      if (t.rows() == 0) app::warn("{}: a header and no rows: nothing to draw from it", t.source);
      const size_t xc = xcol.empty() ? 0 : t.column(xcol);
      if (first_x.empty()) first_x = t.names[xc];
      const std::string name = labels.empty() ? default_label(files[i]) : labels[i];
      for (const auto& yc : ycols) {
        motion::PlotSeries s;
        s.x = t.columns[xc];
        s.y = smooth(t.columns[t.column(yc)], smooth_n);
        s.label = ycols.size() == 1 ? (files.size() == 1 && labels.empty() ? yc : name)
                                    : (files.size() == 1 && labels.empty() ? yc : name + ": " + yc);
        series.push_back(std::move(s));
      }
    }
    opt.x_label = x_label.empty() ? first_x : x_label;
    opt.y_label = !y_label.empty() ? y_label : ycols.size() == 1 ? ycols[0] : "";
    if (smooth_n > 1 && !opt.y_label.empty()) opt.y_label += fmt::format(" (mean of {})", smooth_n);
    motion::write_plot_png(output, series, opt);
    app::info("{} curve(s) from {} file(s) -> {}", series.size(), files.size(), output);
    return 0;
  });
}

// motion-render: draws joint motions (.npy joints or features, record streams) as an H.264 MP4
// or a PNG filmstrip.
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <cstdio>
#include <string>
#include <vector>

#include "common/app.h"
#include "motion/error.h"
#include "motion/record.h"
#include "motion/render.h"

namespace {

constexpr const char* kTool = "motion-render";
constexpr const char* kFooter = R"(Inputs: .npy joints (T, 22, 3) or features (T, 263), record streams (many
records) and '-' (stdin). Every record becomes one cell of the grid; a video lasts as long
as the longest record, and shorter ones hold their last frame. Frames that a record's
meta["edits"] marks are drawn in magenta. A .png output is a contact sheet: one row per
record with --frames evenly spaced frames.

Example:
  motion-render ../shared/data/humanml3d-samples/new_joints/012314.npy -o clip.mp4 \
      --caption "a person walks forward"
  motion-features a.npy -o f.npy && motion-render f.npy -o a.mp4
  motion-render a.npy b.npy c.npy --grid 1x3 --size 320x320 --title compare -o abc.mp4)";

}  // namespace

int main(int argc, char** argv) {
  return app::run(kTool, [&]() {
    CLI::App cli{"Render motions as an H.264 MP4 video or a PNG filmstrip.", kTool};
    std::vector<std::string> inputs;
    std::string output, size = "480x480", grid = "auto", camera = "auto", encoder = "auto";
    std::string caption;
    motion::RenderOptions opt;
    bool no_trajectory = false;
    int64_t limit = 0;
    cli.add_option("inputs", inputs, ".npy files or record streams ('-' = stdin)")->required();
    cli.add_option("-o,--output", output, "output .mp4 (video) or .png (filmstrip)")->required();
    cli.add_option("--size", size, "cell size WIDTHxHEIGHT (even)")->capture_default_str();
    cli.add_option("--fps", opt.fps, "video frame rate")->capture_default_str();
    cli.add_option("--grid", grid, "grid layout: auto or ROWSxCOLS")->capture_default_str();
    cli.add_option("--title", opt.title, "title drawn above the grid");
    cli.add_option("--caption", caption, "caption for records that have none");
    cli.add_option("--frames", opt.filmstrip_frames, "PNG: frames per record")
        ->capture_default_str();
    cli.add_option("--camera", camera, "auto, follow or fixed")->capture_default_str();
    cli.add_option("--limit", limit, "render at most the first N records (0 = all)")
        ->check(CLI::NonNegativeNumber);
    cli.add_flag("--no-trajectory", no_trajectory, "do not draw the root path");
    cli.add_option("--encoder", encoder, "auto, opencv or ffmpeg")->capture_default_str();
    cli.footer(kFooter);
    try {
      cli.parse(argc, argv);
    } catch (const CLI::Success& e) {  // --help: CLI11 prints it
      return cli.exit(e);
    }

    motion::parse_size(size, &opt.width, &opt.height);
    motion::parse_grid(grid, &opt.rows, &opt.cols);
    opt.camera = motion::parse_camera_mode(camera);
    opt.encoder = motion::parse_video_encoder(encoder);
    opt.trajectory = !no_trajectory;
    opt.validate();
    motion::check_render_output(output);

    std::vector<motion::RenderClip> clips;
    for (const auto& in : inputs) {
      if (limit > 0 && static_cast<int64_t>(clips.size()) >= limit) break;
      motion::RecordSource src(in);
      int64_t index = 0;
      while (limit == 0 || static_cast<int64_t>(clips.size()) < limit) {
        auto rec = src.next();
        if (!rec) break;
        clips.push_back(motion::clip_from_record(
            *rec, fmt::format("'{}': record {} ('{}')", src.what(), index, rec->name)));
        if (clips.back().caption.empty()) clips.back().caption = caption;
        ++index;
      }
      if (index == 0 && limit == 0) throw motion::Error(fmt::format("'{}': no records", src.what()));
    }
    const int64_t n = motion::render_to_file(std::move(clips), opt, output);
    fmt::print(stderr, "{}: wrote {} ({} frames)\n", kTool, output, n);
    return 0;
  });
}

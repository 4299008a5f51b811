// motion-render: draws joint motions (.npy joints or features, record streams, dataset folders)
// as an H.264 MP4 or a PNG filmstrip. See docs/render.md.
#include <algorithm>
#include <string>
#include <vector>

#include "common/app.h"
#include "common/args.h"
#include "common/record_io.h"
#include "motion/core/error.h"
#include "motion/core/record.h"
#include "motion/render/render.h"

int main(int argc, char** argv) {
  return app::run("motion-render", [&] {
    auto cli = app::make_cli(
        "motion-render",
        "Renders motions as an H.264 MP4 (by default 20 fps, 480x480 per record) or, for a .png "
        "output, a contact sheet with one row per record. Inputs: .npy joints (T, 22, 3) or "
        "features (T, 263), record streams, dataset folders, - (stdin). Each record is one cell "
        "of the grid; shorter records hold their last frame. Frames that meta[\"edits\"] marks "
        "are drawn in magenta.",
        "motion-render ../shared/data/humanml3d-samples/new_joints/012314.npy -o clip.mp4 "
        "--caption \"a person walks\"\n"
        "  motion-features a.npy -o f.npy && motion-render f.npy -o a.mp4\n"
        "  motion-render a.npy b.npy c.npy --grid 1x3 --size 320x320 --title compare -o abc.mp4\n"
        "  motion-render data/synthetic --limit 6 --frames 8 -o sheet.png");
    app::CommonOptions co;
    std::vector<std::string> inputs{"-"};
    std::string output, size = "480x480", grid = "auto", camera = "auto", encoder = "auto";
    std::string caption;
    motion::RenderOptions opt;
    bool no_trajectory = false;
    int64_t limit = 0;
    cli->add_option("IN", inputs, ".npy files, record streams, dataset folders or - (stdin)");
    cli->add_option("-o,--output", output, "Output: .mp4 (video) or .png (contact sheet)")
        ->required();
    cli->add_option("--size", size, "Cell size WIDTHxHEIGHT (even)")->capture_default_str();
    auto* fps_opt = cli->add_option(
        "--fps", opt.fps, "Video frame rate (default: the records' fps when they agree, else 20)");
    cli->add_option("--grid", grid, "Grid layout: auto or ROWSxCOLS")->capture_default_str();
    cli->add_option("--title", opt.title, "Title drawn above the grid");
    cli->add_option("--caption", caption, "Caption for records that have none");
    cli->add_option("--frames", opt.filmstrip_frames, "PNG: frames per record")
        ->capture_default_str();
    cli->add_option("--camera", camera, "auto, follow or fixed")->capture_default_str();
    cli->add_option("--limit", limit, "Render at most the first N records (0 = all)")
        ->check(CLI::NonNegativeNumber);
    cli->add_flag("--no-trajectory", no_trajectory, "Do not draw the root path");
    cli->add_option("--encoder", encoder, "auto, opencv or ffmpeg")->capture_default_str();
    app::add_split(*cli, co);
    app::add_log_level(*cli);
    app::parse(*cli, argc, argv);

    motion::parse_size(size, &opt.width, &opt.height);
    motion::parse_grid(grid, &opt.rows, &opt.cols);
    opt.camera = motion::parse_camera_mode(camera);
    opt.encoder = motion::parse_video_encoder(encoder);
    opt.trajectory = !no_trajectory;
    opt.validate();
    motion::check_render_output(output);

    std::vector<motion::RenderClip> clips;
    std::vector<double> record_fps;
    auto full = [&] { return limit > 0 && static_cast<int64_t>(clips.size()) >= limit; };
    for (const auto& in : inputs) {
      if (full()) break;
      auto src = app::open_input(in, co.split);
      int64_t index = 0;
      while (!full()) {
        auto rec = src->next();
        if (!rec) break;
        record_fps.push_back(rec->fps);
        clips.push_back(motion::clip_from_record(
            *rec, fmt::format("'{}': record {} ('{}')", src->what(), index, rec->name)));
        if (clips.back().caption.empty()) clips.back().caption = caption;
        ++index;
      }
      if (index == 0 && !full()) throw motion::Error(fmt::format("'{}': no records", src->what()));
    }
    if (fps_opt->count() == 0 && !record_fps.empty() && record_fps[0] > 0 &&
        record_fps[0] <= 240 &&
        std::all_of(record_fps.begin(), record_fps.end(),
                    [&](double f) { return f == record_fps[0]; }))
      opt.fps = record_fps[0];
    const int64_t n = motion::render_to_file(std::move(clips), opt, output);
    app::info("wrote {} ({} frames)", output, n);
    return 0;
  });
}

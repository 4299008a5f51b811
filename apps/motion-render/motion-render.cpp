// motion-render: draws joint motions (.npy joints or features, record streams, dataset folders)
// as an H.264 MP4 or a PNG filmstrip. See docs/render.md.
#include <algorithm>
#include <set>
#include <string>
#include <vector>

#include "common/app.h"
#include "common/args.h"
#include "common/bone_flags.h"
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
        "are drawn in magenta. Each bone is drawn at its median length over the clip (--bone-lengths).",
        "motion-render ../shared/data/humanml3d-samples/new_joints/012314.npy -o clip.mp4 "
        "--caption \"a person walks\"\n"
        "  motion-features a.npy -o f.npy && motion-render f.npy -o a.mp4\n"
        "  motion-render a.npy b.npy c.npy --grid 1x3 --size 320x320 --title compare -o abc.mp4\n"
        "  motion-render data/synthetic --limit 6 --frames 8 -o sheet.png\n"
        "  motion-render data/synthetic --split test -o 'previews/{name}.mp4' --shard 0/2   # one file a record\n"
        "  motion-generate --text \"a person jogs\" | motion-render --bone-lengths off -o raw.mp4   # the stretch as decoded");
    app::CommonOptions co;
    std::vector<std::string> inputs{"-"};
    std::string output, size = "480x480", grid = "auto", camera = "auto", encoder = "auto";
    std::string caption, bones = "clip";
    motion::RenderOptions opt;
    bool no_trajectory = false;
    int64_t limit = 0;
    cli->add_option("IN", inputs, ".npy files, record streams, dataset folders or - (stdin)");
    cli->add_option("-o,--output", output,
                    "Output: .mp4 (video) or .png (contact sheet). With {name} or {index} in it, each record "
                    "is rendered to a file of its own (the name with characters other than A-Z a-z 0-9 . _ - "
                    "as _; the index in the whole input, 6 digits)")
        ->required();
    std::string shard;
    app::add_shard(*cli, shard)->description(
        "With a {name}/{index} output: render only shard I of N, the I-th of N contiguous blocks of the "
        "input's records (default: RANK/WORLD_SIZE or SLURM_PROCID/SLURM_NTASKS when set)");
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
    app::add_bone_lengths(*cli, bones);
    app::add_split(*cli, co);
    app::add_log_level(*cli);
    app::parse(*cli, argc, argv);

    motion::parse_size(size, &opt.width, &opt.height);
    motion::parse_grid(grid, &opt.rows, &opt.cols);
    opt.camera = motion::parse_camera_mode(camera);
    opt.encoder = motion::parse_video_encoder(encoder);
    opt.trajectory = !no_trajectory;
    opt.validate();

    const bool each = output.find("{name}") != std::string::npos || output.find("{index}") != std::string::npos;
    const auto sh = app::resolve_shard(shard);
    if (!each && sh.count > 1)
      throw motion::Error(fmt::format("--shard {}/{} needs one file a record: put {{name}} or {{index}} in -o "
                                      "(got '{}')", sh.index, sh.count, output));
    if (each) {  // one single-cell render a record, for this shard's block of the input
      if (inputs.size() != 1)
        throw motion::Error(fmt::format("-o '{}' renders each record of one input; got {} inputs", output, inputs.size()));
      app::ShardedInput src(inputs[0], co.split, sh);
      std::set<std::string> written;
      int64_t n_files = 0;
      app::for_each_record(src, [&](motion::Record& rec) {
        if (limit > 0 && src.index() >= limit) return;
        std::string name = rec.name;
        for (auto& c : name)
          if (!std::isalnum(static_cast<unsigned char>(c)) && c != '.' && c != '_' && c != '-') c = '_';
        std::string path = output;
        for (auto [key, value] : {std::pair<std::string, std::string>{"{name}", name},
                                  {"{index}", fmt::format("{:06d}", src.index())}})
          for (size_t at; (at = path.find(key)) != std::string::npos;) path.replace(at, key.size(), value);
        motion::check_render_output(path);
        if (!written.insert(path).second)
          throw motion::Error(fmt::format("{}: '{}' was already written for another record; use {{index}} in -o",
                                          src.where(rec), path));
        auto clip = motion::clip_from_record(rec, src.where(rec));
        clip.joints = app::apply_bone_lengths(bones, clip.joints);
        if (clip.caption.empty()) clip.caption = caption;
        auto o = opt;
        if (fps_opt->count() == 0 && rec.fps > 0 && rec.fps <= 240) o.fps = rec.fps;
        std::vector<motion::RenderClip> one;
        one.push_back(std::move(clip));
        const int64_t frames = motion::render_to_file(std::move(one), o, path);
        app::info("wrote {} ({} frames)", path, frames);
        ++n_files;
      });
      app::info("{} files", n_files);
      return 0;
    }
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
        clips.back().joints = app::apply_bone_lengths(bones, clips.back().joints);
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

// MP4 / PNG previews (libmotion/render, motion/render/render.h), as motion-render.
#include <pybind11/stl.h>

#include <algorithm>
#include <optional>

#include "arrays.h"
#include "common.h"
#include "motion/render/render.h"
#include "motion/stream/record_stream.h"

namespace bipo_py {

void bind_render(py::module_& m) {
  m.def(
      "render",
      [](const py::handle& clips, const py::handle& path, int width, int height,
         std::optional<double> fps, const std::string& grid, const std::string& title,
         const std::string& camera, int filmstrip_frames, bool trajectory,
         const std::string& encoder) {
        std::vector<py::object> items;
        if (py::isinstance<motion::Record>(clips) || py::isinstance<py::array>(clips)) {
          items.push_back(py::reinterpret_borrow<py::object>(clips));
        } else {
          for (const auto& c : py::reinterpret_borrow<py::iterable>(clips))
            items.push_back(py::reinterpret_borrow<py::object>(c));
        }
        std::vector<motion::RenderClip> rc;
        std::vector<double> record_fps;
        for (size_t i = 0; i < items.size(); ++i) {
          const std::string what = "clip " + std::to_string(i);
          if (py::isinstance<motion::Record>(items[i])) {
            const auto& r = items[i].cast<const motion::Record&>();
            record_fps.push_back(r.fps);
            rc.push_back(motion::clip_from_record(r, what));
          } else {
            const py::array a = as_array(items[i]);
            require_float(a, what);
            motion::Record r =
                motion::record_from_npy(numpy_to_npy(a, what), "clip" + std::to_string(i), what);
            rc.push_back(motion::clip_from_record(r, what));
          }
        }
        motion::RenderOptions opt;
        opt.width = width;
        opt.height = height;
        // As motion-render: the records' fps when they agree, else 20.
        opt.fps = 20.0;
        if (fps)
          opt.fps = *fps;
        else if (!record_fps.empty() && std::all_of(record_fps.begin(), record_fps.end(),
                                                    [&](double f) { return f == record_fps[0]; }))
          opt.fps = record_fps[0];
        motion::parse_grid(grid, &opt.rows, &opt.cols);
        opt.title = title;
        opt.camera = motion::parse_camera_mode(camera);
        opt.filmstrip_frames = filmstrip_frames;
        opt.trajectory = trajectory;
        opt.encoder = motion::parse_video_encoder(encoder);
        opt.validate();
        const std::string p = path_str(path);
        motion::check_render_output(p);
        py::gil_scoped_release nogil;
        return motion::render_to_file(std::move(rc), opt, p);
      },
      py::arg("clips"), py::arg("path"), py::arg("width") = 480, py::arg("height") = 480,
      py::arg("fps") = py::none(), py::arg("grid") = "auto", py::arg("title") = "",
      py::arg("camera") = "auto", py::arg("filmstrip_frames") = 8, py::arg("trajectory") = true,
      py::arg("encoder") = "auto",
      R"(Renders clips to an H.264 .mp4 (a grid of cells) or a .png filmstrip, by the extension, as
motion-render. clips: a Record, an array (joints [T, 22, 3] or unnormalized features [T, 263]),
or a list of them; records draw their name, first caption and edited frames. fps None: the
records' fps when they agree, else 20. grid: "auto" or
"RxC"; camera: auto, follow, fixed; encoder: auto, opencv, ffmpeg. Returns the frames written.)");
}

}  // namespace bipo_py

// Throughput of motion-render: drawing frames (CPU time of this thread) and whole videos
// (drawing + H.264 encoding; CPU time of the process, its encoder threads and the ffmpeg child,
// and wall time), on the HumanML3D sample clip 012314 (170 frames).
//
//   bench_render [DATA_DIR] [OUT_DIR]
//
// DATA_DIR is the shared data folder (default $BIPO_TEST_DATA, else ../shared/data); OUT_DIR
// (default /tmp) receives the videos.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <sys/resource.h>
#include <string>
#include <vector>

#include "motion/io/npy.h"
#include "motion/render/render.h"

using namespace motion;

namespace {

double cpu_seconds(clockid_t id) {
  timespec ts;
  clock_gettime(id, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}
// CPU time of this process and of its waited-for children (the ffmpeg encoder).
double all_cpu_seconds() {
  double s = 0;
  for (int who : {RUSAGE_SELF, RUSAGE_CHILDREN}) {
    rusage u{};
    getrusage(who, &u);
    s += u.ru_utime.tv_sec + u.ru_stime.tv_sec + 1e-6 * (u.ru_utime.tv_usec + u.ru_stime.tv_usec);
  }
  return s;
}
double wall_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

void bench_draw(const char* label, std::vector<RenderClip> clips, RenderOptions opt) {
  Renderer r(std::move(clips), opt);
  Image img;
  r.draw_frame(0, &img);  // warm-up
  int64_t n = 0;
  const double t0 = cpu_seconds(CLOCK_THREAD_CPUTIME_ID);
  double t1 = t0;
  while (t1 - t0 < 1.0) {
    for (int64_t t = 0; t < r.n_frames(); ++t, ++n) r.draw_frame(t, &img);
    t1 = cpu_seconds(CLOCK_THREAD_CPUTIME_ID);
  }
  std::printf("draw   %-28s %5dx%-5d %8.1f frames/s (thread CPU)\n", label, r.frame_width(),
              r.frame_height(), n / (t1 - t0));
}

void bench_video(const char* label, std::vector<RenderClip> clips, RenderOptions opt,
                 const std::string& path) {
  const double c0 = all_cpu_seconds(), w0 = wall_seconds();
  Renderer r(std::move(clips), opt);
  r.write_video(path);
  const double c1 = all_cpu_seconds(), w1 = wall_seconds();
  std::printf("video  %-28s %5dx%-5d %8.1f frames/s (CPU incl. encoder), %6.1f frames/s (wall)\n",
              label, r.frame_width(), r.frame_height(), r.n_frames() / (c1 - c0),
              r.n_frames() / (w1 - w0));
}

}  // namespace

int main(int argc, char** argv) {
  std::string data = argc > 1 ? argv[1] : "";
  if (data.empty()) data = std::getenv("BIPO_TEST_DATA") ? std::getenv("BIPO_TEST_DATA") : "../shared/data";
  const std::string out = argc > 2 ? argv[2] : "/tmp";
  RenderClip clip;
  try {
    clip.name = "012314";
    clip.joints = read_npy_f32(data + "/humanml3d-samples/new_joints/012314.npy");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_render: %s\n", e.what());
    return 1;
  }
  clip.caption = "a person walks to the side, turns around and walks back";
  RenderOptions one;  // 480x480
  RenderOptions four;
  four.width = four.height = 320;
  bench_draw("1 clip, 480x480", {clip}, one);
  bench_draw("2x2 grid, 320x320 cells", {clip, clip, clip, clip}, four);
  RenderOptions cv = one, ff = one;
  cv.encoder = VideoEncoder::kOpenCV;
  ff.encoder = VideoEncoder::kFfmpeg;
  bench_video("1 clip, opencv encoder", {clip}, cv, out + "/bench_render_cv.mp4");
  bench_video("1 clip, ffmpeg encoder", {clip}, ff, out + "/bench_render_ff.mp4");
  return 0;
}

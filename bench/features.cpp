// Single-threaded throughput of HumanML3D feature extraction (process_file) and recovery
// (recover_from_ric), on the sample clips and on clips of growing length.
//
//   bench_features [DATA_DIR] [--seconds S] [--wall]
//
// DATA_DIR is the shared data folder (default $BIPO_TEST_DATA); its humanml3d-samples clips are
// used when present, otherwise a synthetic forward-kinematics walk.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>
#include <ctime>
#include <vector>

#include "motion/core/features.h"
#include "motion/io/npy.h"
#include "motion/core/skeleton.h"

using namespace motion;
using Clock = std::chrono::steady_clock;

namespace {

double g_min_seconds = 0.5;
volatile float g_sink = 0;

bool g_wall = false;  // --wall: wall-clock time instead of this thread's CPU time

double now_seconds() {
  if (g_wall) return std::chrono::duration<double>(Clock::now().time_since_epoch()).count();
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// Runs fn repeatedly for at least g_min_seconds; returns seconds per call (best of 15 rounds).
// The default clock is the thread's CPU time, so that other load on a shared machine does not
// count; --wall switches to wall-clock time.
template <typename Fn>
double time_per_call(Fn&& fn) {
  fn();  // warm up (sizes the per-thread work buffers)
  double best = 1e30;
  for (int round = 0; round < 15; ++round) {
    int64_t n = 0;
    const double t0 = now_seconds();
    double el = 0;
    do {
      fn();
      ++n;
      el = now_seconds() - t0;
    } while (el < g_min_seconds / 15);
    best = std::min(best, el / static_cast<double>(n));
  }
  return best;
}

// A clip of exactly `len` frames made from `src` by playing it forwards and backwards, so the
// motion stays continuous.
FloatArray ping_pong(const FloatArray& src, int64_t len) {
  const int64_t T = src.dim(0), per = src.dim(1) * 3;
  FloatArray out({len, src.dim(1), 3});
  for (int64_t t = 0; t < len; ++t) {
    const int64_t cyc = t % (2 * T - 2);
    const int64_t s = cyc < T ? cyc : 2 * T - 2 - cyc;
    std::memcpy(out.ptr() + t * per, src.ptr() + s * per, sizeof(float) * per);
  }
  return out;
}

FloatArray synthetic_walk(int T) {
  const Skeleton& skel = Skeleton::t2m();
  const int J = skel.n_joints;
  DoubleArray rot({T, J, 4}), root({T, 3});
  for (int t = 0; t < T; ++t) {
    for (int j = 0; j < J; ++j) {
      const double a = (j == 0 ? 0.01 * t : 0.3 * std::sin(0.3 * t + j));
      const Eigen::Quaterniond q(Eigen::AngleAxisd(a, j == 0 ? Eigen::Vector3d::UnitY()
                                                             : Eigen::Vector3d::UnitX()));
      double* o = rot.ptr() + (t * J + j) * 4;
      o[0] = q.w(), o[1] = q.x(), o[2] = q.y(), o[3] = q.z();
    }
    root.data[3 * t] = 0.0, root.data[3 * t + 1] = 0.9, root.data[3 * t + 2] = 0.05 * t;
  }
  const DoubleArray p = forward_kinematics(skel, rot, root);
  FloatArray f(p.shape);
  for (int64_t i = 0; i < p.numel(); ++i) f.data[i] = static_cast<float>(p.data[i]);
  return f;
}

}  // namespace

int main(int argc, char** argv) {
  std::string data_dir;
  if (const char* e = std::getenv("BIPO_TEST_DATA")) data_dir = e;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--seconds") && i + 1 < argc)
      g_min_seconds = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--wall"))
      g_wall = true;
    else
      data_dir = argv[i];
  }

  struct Clip {
    std::string id;
    FloatArray joints;    // [T, 22, 3] raw-equivalent input
    FloatArray features;  // [T-1, 263]
  };
  std::vector<Clip> clips;
  const std::string samples = data_dir + "/humanml3d-samples/new_joints";
  if (!data_dir.empty() && std::filesystem::is_directory(samples)) {
    std::vector<std::string> ids;
    for (const auto& e : std::filesystem::directory_iterator(samples))
      if (e.path().extension() == ".npy") ids.push_back(e.path().stem().string());
    std::sort(ids.begin(), ids.end());
    for (const auto& id : ids) {
      Clip c{id, read_npy_f32(samples + "/" + id + ".npy"), {}};
      c.features = extract_features(c.joints);
      clips.push_back(std::move(c));
    }
  } else {
    Clip c{"synthetic_walk", synthetic_walk(200), {}};
    c.features = extract_features(c.joints);
    clips.push_back(std::move(c));
  }

  std::printf("single-threaded, float32 in/out, float64 inside; times are %s, best of 15\n\n",
              g_wall ? "wall clock" : "thread CPU time");
  std::printf("%-16s %6s %12s %12s %14s %12s %12s %14s\n", "clip", "frames", "extract_us",
              "clips/s", "frames/s", "recover_us", "clips/s", "frames/s");
  double ex_total = 0, re_total = 0;
  int64_t frames_total = 0;
  for (const auto& c : clips) {
    const int64_t T = c.joints.dim(0);
    const double ex = time_per_call([&] { g_sink = g_sink + extract_features(c.joints).data[0]; });
    const double re = time_per_call([&] { g_sink = g_sink + recover_joints(c.features).data[0]; });
    std::printf("%-16s %6lld %12.1f %12.0f %14.0f %12.1f %12.0f %14.0f\n", c.id.c_str(),
                static_cast<long long>(T), ex * 1e6, 1 / ex, T / ex, re * 1e6, 1 / re,
                (T - 1) / re);
    ex_total += ex, re_total += re, frames_total += T;
  }
  std::printf("%-16s %6lld %12.1f %12.0f %14.0f %12.1f %12.0f %14.0f\n\n", "all (mean)",
              static_cast<long long>(frames_total / static_cast<int64_t>(clips.size())),
              ex_total / clips.size() * 1e6, clips.size() / ex_total, frames_total / ex_total,
              re_total / clips.size() * 1e6, clips.size() / re_total,
              (frames_total - static_cast<int64_t>(clips.size())) / re_total);

  std::printf("scaling with clip length (source: %s played forwards and backwards)\n",
              clips[0].id.c_str());
  std::printf("%8s %12s %14s %12s %14s\n", "frames", "extract_us", "ns/frame", "recover_us",
              "ns/frame");
  for (int64_t len : {50, 100, 200, 400, 800, 1600}) {
    const FloatArray j = ping_pong(clips[0].joints, len);
    const FloatArray f = extract_features(j);
    const double ex = time_per_call([&] { g_sink = g_sink + extract_features(j).data[0]; });
    const double re = time_per_call([&] { g_sink = g_sink + recover_joints(f).data[0]; });
    std::printf("%8lld %12.1f %14.0f %12.1f %14.0f\n", static_cast<long long>(len), ex * 1e6,
                ex * 1e9 / len, re * 1e6, re * 1e9 / (len - 1));
  }
  return 0;
}

#include "motion/render/render.h"

#include <fmt/format.h>
#include <unistd.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/core/utils/logger.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <random>
#include <sstream>

#include "motion/core/error.h"
#include "motion/core/features.h"
#include "motion/io/file.h"

namespace motion {
namespace {

using Vec3 = Eigen::Vector3d;

// Edit masks: bit 0 = Root (trajectory), bit c + 1 = kinematic chain c.
constexpr const char* kPartNames[] = {"Root", "R_Leg", "L_Leg", "Backbone", "R_Arm", "L_Arm"};
constexpr int kNumParts = 6;
constexpr uint8_t kAllParts = (1u << kNumParts) - 1;

// BGR. Chains in Skeleton order: right leg, left leg, spine, right arm, left arm.
// Right side warm (red, orange), left side cool (blue, cyan), spine neutral.
const cv::Scalar kChainColors[] = {{40, 40, 215}, {205, 95, 25}, {75, 75, 75},
                                   {0, 140, 255}, {215, 175, 0}};
const cv::Scalar kEditColor{200, 20, 200};
// Edited chains stay told apart by side: right deep magenta, left light pink, spine magenta.
const cv::Scalar kEditChainColors[] = {{150, 0, 160}, {235, 130, 240}, {200, 20, 200},
                                       {150, 0, 160}, {235, 130, 240}};
const cv::Scalar kBackgroundTop{250, 250, 250};
const cv::Scalar kBackgroundBottom{232, 232, 232};
const cv::Scalar kGridColor{180, 180, 180};
const cv::Scalar kShadowColor{205, 205, 205};
const cv::Scalar kPathFuture{200, 200, 200};
const cv::Scalar kPathPast{110, 110, 110};
const cv::Scalar kTextColor{30, 30, 30};
const cv::Scalar kDimText{110, 110, 110};

constexpr double kFovY = 30.0 * M_PI / 180.0;
constexpr double kElevation = 22.0 * M_PI / 180.0;  // camera above the horizon
constexpr double kAzimuth = 35.0 * M_PI / 180.0;    // from the body's front toward its right
constexpr double kNear = 0.05;
constexpr double kGridStep = 0.5;  // metres
constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;

cv::Scalar mix(const cv::Scalar& a, const cv::Scalar& b, double t) {
  return a * (1.0 - t) + b * t;
}

std::string lower(std::string s) {
  for (auto& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

int part_index(const std::string& name) {
  for (int p = 0; p < kNumParts; ++p)
    if (lower(name) == lower(kPartNames[p])) return p;
  return -1;
}

// Hershey fonts are ASCII only.
std::string printable(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (unsigned char c : s) {
    if (c == '\n' || c == '\t' || c == '\r')
      out += ' ';
    else if (c >= 32 && c < 127)
      out += static_cast<char>(c);
    else if ((c & 0xC0) != 0x80)  // one '?' per UTF-8 sequence
      out += '?';
  }
  return out;
}

const Skeleton& skeleton_of(const RenderClip& c) {
  return c.skeleton ? *c.skeleton : Skeleton::by_joint_count(static_cast<int>(c.joints.dim(1)));
}

struct Camera {
  Vec3 eye;
  Eigen::Matrix3d rot;  // rows: right, up, forward (camera space: x right, y up, z depth)
  double focal = 1.0;
  double cx = 0.0, cy = 0.0;

  Vec3 to_cam(const Vec3& p) const { return rot * (p - eye); }
  cv::Point2d to_px(const Vec3& c) const {
    return {cx + focal * c.x() / c.z(), cy - focal * c.y() / c.z()};
  }
};

Camera look_at(const Vec3& target, const Vec3& dir, double dist, double focal, double cx,
               double cy) {
  Camera cam;
  cam.eye = target + dir * dist;
  const Vec3 fwd = (target - cam.eye).normalized();
  const Vec3 right = fwd.cross(Vec3::UnitY()).normalized();
  const Vec3 up = right.cross(fwd);
  cam.rot.row(0) = right;
  cam.rot.row(1) = up;
  cam.rot.row(2) = fwd;
  cam.focal = focal;
  cam.cx = cx;
  cam.cy = cy;
  return cam;
}

// Clips the camera-space segment to z >= kNear; false when nothing is left.
bool clip_near(Vec3* a, Vec3* b) {
  if (a->z() < kNear && b->z() < kNear) return false;
  if (a->z() < kNear) *a = *b + (*a - *b) * ((b->z() - kNear) / (b->z() - a->z()));
  if (b->z() < kNear) *b = *a + (*b - *a) * ((a->z() - kNear) / (a->z() - b->z()));
  return true;
}

// Clip limits for cv::line: far-off points would overflow its fixed-point arithmetic.
cv::Point2d clamp_px(cv::Point2d p) {
  constexpr double kLim = 1e5;
  return {std::clamp(p.x, -kLim, kLim), std::clamp(p.y, -kLim, kLim)};
}

constexpr int kShift = 4;  // sub-pixel bits for cv::line / cv::circle
cv::Point fixed_pt(cv::Point2d p) {
  p = clamp_px(p);
  return {static_cast<int>(std::lround(p.x * (1 << kShift))),
          static_cast<int>(std::lround(p.y * (1 << kShift)))};
}

void line3d(cv::Mat& img, const Camera& cam, const Vec3& a, const Vec3& b,
            const cv::Scalar& color, int thickness) {
  Vec3 ca = cam.to_cam(a), cb = cam.to_cam(b);
  if (!clip_near(&ca, &cb)) return;
  cv::line(img, fixed_pt(cam.to_px(ca)), fixed_pt(cam.to_px(cb)), color, thickness, cv::LINE_AA,
           kShift);
}

// Greedy word wrap to max_width pixels, at most max_lines lines (the last one ends in "...").
std::vector<std::string> wrap_text(const std::string& text, double scale, int thickness,
                                   int max_width, int max_lines) {
  std::istringstream is(printable(text));
  std::vector<std::string> words;
  for (std::string w; is >> w;) words.push_back(w);
  std::vector<std::string> lines;
  auto width = [&](const std::string& s) {
    int base = 0;
    return cv::getTextSize(s, kFont, scale, thickness, &base).width;
  };
  std::string cur;
  size_t i = 0;
  for (; i < words.size(); ++i) {
    std::string w = words[i];
    while (width(w) > max_width && w.size() > 1) w.pop_back();  // a word wider than the cell
    const std::string cand = cur.empty() ? w : cur + " " + w;
    if (width(cand) <= max_width || cur.empty()) {
      cur = cand;
      continue;
    }
    lines.push_back(cur);
    cur = w;
    if (static_cast<int>(lines.size()) == max_lines) break;
  }
  if (!cur.empty() && static_cast<int>(lines.size()) < max_lines) {
    lines.push_back(cur);
    cur.clear();
    ++i;
  }
  if (i < words.size() || !cur.empty()) {  // truncated: end the last line with "..."
    std::string& last = lines.back();
    while (!last.empty() && width(last + "...") > max_width) last.pop_back();
    last += "...";
  }
  return lines;
}

std::string truncate_to(const std::string& s, double scale, int thickness, int max_width) {
  std::string out = printable(s);
  int base = 0;
  if (cv::getTextSize(out, kFont, scale, thickness, &base).width <= max_width) return out;
  while (!out.empty() && cv::getTextSize(out + "...", kFont, scale, thickness, &base).width >
                             max_width)
    out.pop_back();
  return out + "...";
}

bool has_ffmpeg_binary() {
  const char* path = std::getenv("PATH");
  if (!path) return false;
  std::istringstream is(path);
  for (std::string dir; std::getline(is, dir, ':');) {
    if (dir.empty()) continue;
    if (access((dir + "/ffmpeg").c_str(), X_OK) == 0) return true;
  }
  return false;
}

std::string shell_quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

// A video encoder that takes BGR frames of one size.
class FrameSink {
 public:
  virtual ~FrameSink() = default;
  virtual void write(const cv::Mat& frame) = 0;
  virtual void close() = 0;  // throws on failure
};

class OpenCvSink : public FrameSink {
 public:
  bool open(const std::string& path, double fps, cv::Size size) {
    // A failed open logs to stderr; the caller reports it in one line (or falls back).
    const auto level = cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT);
    struct Restore {
      cv::utils::logging::LogLevel level;
      ~Restore() { cv::utils::logging::setLogLevel(level); }
    } restore{level};
    return writer_.open(path, cv::CAP_FFMPEG, cv::VideoWriter::fourcc('a', 'v', 'c', '1'), fps,
                        size, true);
  }
  void write(const cv::Mat& frame) override { writer_.write(frame); }
  void close() override { writer_.release(); }

 private:
  cv::VideoWriter writer_;
};

// Ignores SIGPIPE while alive, so that a dead ffmpeg gives a write error, not a dead process.
class ScopedIgnoreSigpipe {
 public:
  ScopedIgnoreSigpipe() { old_ = std::signal(SIGPIPE, SIG_IGN); }
  ~ScopedIgnoreSigpipe() { std::signal(SIGPIPE, old_); }

 private:
  void (*old_)(int);
};

class FfmpegSink : public FrameSink {
 public:
  FfmpegSink(const std::string& path, double fps, cv::Size size) {
    const std::string cmd = fmt::format(
        "ffmpeg -hide_banner -nostdin -loglevel error -y -f rawvideo -pix_fmt bgr24 -s {}x{} "
        "-r {} -i - -an -c:v libx264 -preset veryfast -crf 20 -pix_fmt yuv420p "
        "-movflags +faststart -f mp4 {}",
        size.width, size.height, fps, shell_quote(path));
    pipe_ = popen(cmd.c_str(), "w");
    if (!pipe_) throw Error(fmt::format("cannot start ffmpeg: {}", std::strerror(errno)));
  }
  ~FfmpegSink() override {
    if (pipe_) pclose(pipe_);
  }
  void write(const cv::Mat& frame) override {
    if (failed_) return;
    for (int y = 0; y < frame.rows; ++y) {
      const size_t n = static_cast<size_t>(frame.cols) * 3;
      if (std::fwrite(frame.ptr(y), 1, n, pipe_) != n) {
        failed_ = true;
        return;
      }
    }
  }
  void close() override {
    const int status = pclose(pipe_);
    pipe_ = nullptr;
    if (failed_ || status != 0)
      throw Error(fmt::format("ffmpeg (libx264) failed (exit status {})", status));
  }

 private:
  FILE* pipe_ = nullptr;
  bool failed_ = false;
  ScopedIgnoreSigpipe sigpipe_;
};

// A temporary path beside `path` that keeps its extension (the container is chosen by it) and
// is removed unless release()d.
class TempPath {
 public:
  explicit TempPath(const std::string& path) {
    namespace fs = std::filesystem;
    const fs::path p(path);
    std::random_device rd;
    const std::string name = fmt::format(".{}.tmp.{}.{:x}{}", p.filename().string(),
                                         static_cast<long>(getpid()), rd(),
                                         p.extension().string());
    tmp_ = (p.parent_path() / name).string();
  }
  ~TempPath() {
    if (!tmp_.empty()) std::remove(tmp_.c_str());
  }
  const std::string& path() const { return tmp_; }
  void rename_to(const std::string& path) {
    if (std::rename(tmp_.c_str(), path.c_str()) != 0)
      throw Error(
          fmt::format("'{}': cannot rename temporary file: {}", path, std::strerror(errno)));
    tmp_.clear();
  }

 private:
  std::string tmp_;
};

}  // namespace

// ---------------------------------------------------------------------------------------------

void check_render_clip(const RenderClip& clip, const std::string& what_in) {
  const auto& j = clip.joints;
  const std::string what = what_in.empty() ? fmt::format("clip '{}'", clip.name) : what_in;
  if (j.ndim() != 3 || j.dim(2) != 3 || j.dim(0) < 1)
    throw Error(fmt::format("{}: expected joints (T >= 1, J, 3), got {}", what,
                            shape_str(j.shape)));
  if (static_cast<int64_t>(j.data.size()) != shape_numel(j.shape))
    throw Error(fmt::format("{}: joints hold {} values, shape {} needs {}", what, j.data.size(),
                            shape_str(j.shape), shape_numel(j.shape)));
  const Skeleton* skel = clip.skeleton;
  if (!skel) {
    try {
      skel = &Skeleton::by_joint_count(static_cast<int>(j.dim(1)));
    } catch (const std::exception& e) {
      rethrow_with_context(what, e);
    }
  }
  if (j.dim(1) != skel->n_joints)
    throw Error(fmt::format("{}: expected joints (T, {}, 3) for skeleton '{}', got {}", what,
                            skel->n_joints, skel->name, shape_str(j.shape)));
  const int64_t n_j = j.dim(1);
  for (int64_t i = 0; i < j.numel(); ++i) {
    if (!std::isfinite(j.data[i]))
      throw Error(fmt::format("{}: joint value {} at frame {}, joint {}, axis {}", what,
                              j.data[i], i / (3 * n_j), (i / 3) % n_j, "xyz"[i % 3]));
  }
  for (const auto& e : clip.edits) {
    if (e.begin < 0 || e.end < e.begin)
      throw Error(fmt::format("{}: bad edit range [{}, {})", what, e.begin, e.end));
    for (const auto& p : e.parts)
      if (part_index(p) < 0)
        throw Error(fmt::format(
            "{}: unknown edited part '{}' (expected Root, R_Leg, L_Leg, Backbone, R_Arm or "
            "L_Arm)",
            what, p));
  }
}

RenderClip clip_from_record(const Record& r, const std::string& what_in) {
  const std::string what = what_in.empty() ? fmt::format("record '{}'", r.name) : what_in;
  RenderClip clip;
  clip.name = r.name;
  if (!r.captions.empty()) clip.caption = r.captions.front();
  // An edited record keeps its source's captions; the edit's own prompt is in meta.editor.
  if (r.meta.is_object() && r.meta.contains("editor") && r.meta["editor"].is_object()) {
    const auto& ed = r.meta["editor"];
    if (ed.contains("caption") && ed["caption"].is_string()) {
      const std::string edit = ed["caption"].get<std::string>();
      if (!edit.empty() && edit != clip.caption)
        clip.caption = clip.caption.empty() ? fmt::format("edit: {}", edit)
                                            : fmt::format("{} / edit: {}", clip.caption, edit);
    }
  }
  try {
    clip.edits = record_edits(r);
  } catch (const std::exception& e) {
    rethrow_with_context(what, e);
  }
  const Shape& s = r.payload.shape;
  auto bad_shape = [&]() {
    return Error(fmt::format("{}: expected joints (T, 22, 3) or features (T, 263), got {}", what,
                             shape_str(s)));
  };
  if (r.kind == RecordKind::kJoints) {
    if (s.size() != 3 || s[2] != 3 || (s[1] != 22 && s[1] != 21)) throw bad_shape();
    try {
      clip.joints = r.floats();
    } catch (const std::exception& e) {
      rethrow_with_context(what, e);
    }
    clip.skeleton = &Skeleton::by_joint_count(static_cast<int>(s[1]));
  } else if (r.kind == RecordKind::kFeatures) {
    if (s.size() != 2 || (s[1] != 263 && s[1] != 251)) throw bad_shape();
    if (r.meta.contains("normalized") && r.meta["normalized"] == true)
      throw Error(fmt::format(
          "{}: features are normalized; denormalize them first (motion-norm --inverse)", what));
    try {
      const FloatArray f = r.floats();
      for (int64_t i = 0; i < f.numel(); ++i)
        if (!std::isfinite(f.data[i]))
          throw Error(fmt::format("feature value {} at frame {}, dim {}", f.data[i], i / s[1],
                                  i % s[1]));
      clip.skeleton = &Skeleton::by_feature_dim(static_cast<int>(s[1]));
      clip.joints = recover_joints(f, *clip.skeleton);
    } catch (const std::exception& e) {
      rethrow_with_context(what, e);
    }
  } else {
    throw Error(fmt::format("{}: cannot render a '{}' record (expected joints or features)", what,
                            record_kind_name(r.kind)));
  }
  check_render_clip(clip, what);
  return clip;
}

CameraMode parse_camera_mode(const std::string& s) {
  if (s == "auto") return CameraMode::kAuto;
  if (s == "follow") return CameraMode::kFollow;
  if (s == "fixed") return CameraMode::kFixed;
  throw Error(fmt::format("unknown camera mode '{}' (expected auto, follow or fixed)", s));
}

VideoEncoder parse_video_encoder(const std::string& s) {
  if (s == "auto") return VideoEncoder::kAuto;
  if (s == "opencv") return VideoEncoder::kOpenCV;
  if (s == "ffmpeg") return VideoEncoder::kFfmpeg;
  throw Error(fmt::format("unknown video encoder '{}' (expected auto, opencv or ffmpeg)", s));
}

void RenderOptions::validate() const {
  auto even_in_range = [](int v) { return v >= 96 && v <= 4096 && v % 2 == 0; };
  if (!even_in_range(width) || !even_in_range(height))
    throw Error(fmt::format("render size {}x{}: width and height must be even and in 96..4096",
                            width, height));
  if (!(fps > 0.0 && fps <= 240.0))
    throw Error(fmt::format("render fps {}: expected a value in (0, 240]", fps));
  if (rows < 0 || cols < 0 || (rows == 0) != (cols == 0))
    throw Error(fmt::format("render grid {}x{}: expected both >= 1, or both 0 (auto)", rows, cols));
  if (filmstrip_frames < 1 || filmstrip_frames > 64)
    throw Error(fmt::format("filmstrip frames {}: expected 1..64", filmstrip_frames));
}

namespace {
bool parse_pair(const std::string& spec, int* a, int* b) {
  const auto x = spec.find('x');
  if (x == std::string::npos || x == 0 || x + 1 == spec.size()) return false;
  for (size_t i = 0; i < spec.size(); ++i)
    if (i != x && !std::isdigit(static_cast<unsigned char>(spec[i]))) return false;
  if (x > 6 || spec.size() - x - 1 > 6) return false;
  *a = std::stoi(spec.substr(0, x));
  *b = std::stoi(spec.substr(x + 1));
  return true;
}
}  // namespace

void parse_size(const std::string& spec, int* width, int* height) {
  if (!parse_pair(spec, width, height))
    throw Error(fmt::format("bad size '{}': expected WIDTHxHEIGHT, e.g. 480x480", spec));
}

void parse_grid(const std::string& spec, int* rows, int* cols) {
  if (spec == "auto") {
    *rows = *cols = 0;
    return;
  }
  if (!parse_pair(spec, rows, cols) || *rows < 1 || *cols < 1)
    throw Error(fmt::format("bad grid '{}': expected 'auto' or ROWSxCOLS, e.g. 2x3", spec));
}

GridShape grid_shape(int n_clips, int rows, int cols) {
  if (n_clips < 1) throw Error("nothing to render: no clips");
  GridShape g;
  if (rows == 0 && cols == 0) {
    g.cols = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(n_clips)) - 1e-9));
    g.rows = (n_clips + g.cols - 1) / g.cols;
    return g;
  }
  if (static_cast<int64_t>(rows) * cols < n_clips)
    throw Error(fmt::format("grid {}x{} has {} cells for {} clips", rows, cols, rows * cols,
                            n_clips));
  g.rows = rows;
  g.cols = cols;
  return g;
}

// ---------------------------------------------------------------------------------------------

struct ClipView {
  RenderClip clip;
  const Skeleton* skel = nullptr;
  int64_t n_frames = 0;
  std::vector<Camera> cams;      // [T] (all equal for a fixed camera)
  std::vector<uint8_t> edit;     // [T] part mask
  std::vector<Vec3> path;        // [T] root on the ground
  double floor = 0.0;
  Vec3 grid_center{0, 0, 0};
  double grid_radius = 3.0;
  double cam_dist = 3.0;
  double unit = 1.0;             // data units per metre (1000 for millimetres)
  bool follow = false;
  std::vector<Vec3> targets;    // [T] follow targets (follow mode only)
  bool has_edits = false;
  std::vector<std::string> caption_lines;
  std::string head_label;        // name
};

struct Renderer::Impl {
  RenderOptions opt;
  GridShape grid;
  std::vector<ClipView> views;
  int64_t n_frames = 0;
  int title_h = 0;
  cv::Mat canvas;      // the whole frame
  cv::Mat cell_bg;     // background gradient of one cell
  // Layout of a cell (pixels).
  double text_scale = 0.5;
  int text_thick = 1;
  int line_h = 16;
  int margin = 8;
  int footer_h = 24;
  int bone_px = 4;
  struct Bone {
    double depth;
    int chain;
    cv::Point2d a, b;
    double za, zb;
  };
  std::vector<Bone> bones;             // scratch, reserved
  std::vector<Vec3> cam_joints;        // scratch [J]

  Vec3 joint(const ClipView& v, int64_t t, int j) const {
    const float* p = v.clip.joints.ptr() + (t * v.skel->n_joints + j) * 3;
    return {p[0], p[1], p[2]};
  }

  void setup_clip(ClipView& v);
  void draw_cell(const ClipView& v, int64_t t, cv::Mat& cell);
  void draw_title(cv::Mat& img);
};

namespace {
// Box filter of radius r, applied twice (a triangle filter), edges clamped.
std::vector<double> smooth(const std::vector<double>& x, int r) {
  const int n = static_cast<int>(x.size());
  std::vector<double> a = x, b(n);
  for (int pass = 0; pass < 2; ++pass) {
    for (int i = 0; i < n; ++i) {
      double s = 0;
      for (int k = -r; k <= r; ++k) s += a[std::clamp(i + k, 0, n - 1)];
      b[i] = s / (2 * r + 1);
    }
    std::swap(a, b);
  }
  return a;
}
}  // namespace

void Renderer::Impl::setup_clip(ClipView& v) {
  auto& J = v.clip.joints;
  const int n_j = v.skel->n_joints;
  const int64_t T = v.n_frames;
  const auto& chains = v.skel->chains;

  // Units: the scene (grid step, head size, margins) is in metres. Data in other units (KIT-ML
  // is in millimetres) is scaled by the power of ten that makes the leg (the right-leg chain
  // below the hip, ~0.9 m) about a metre.
  if (!chains.empty() && chains[0].size() >= 3) {
    double leg = 0;
    const int64_t n = std::min<int64_t>(T, 10);
    for (int64_t t = 0; t < n; ++t)
      for (size_t i = 1; i + 1 < chains[0].size(); ++i)
        leg += (joint(v, t, chains[0][i + 1]) - joint(v, t, chains[0][i])).norm() / n;
    if (leg > 0 && std::isfinite(leg)) {
      v.unit = std::pow(10.0, std::round(std::log10(leg / 0.9)));
      if (v.unit != 1.0)
        for (float& x : J.data) x = static_cast<float>(x / v.unit);
    }
  }

  // Floor and body extent.
  double floor = 1e30, top = -1e30;
  for (int64_t i = 0; i < J.numel(); i += 3) {
    floor = std::min(floor, static_cast<double>(J.data[i + 1]));
    top = std::max(top, static_cast<double>(J.data[i + 1]));
  }
  v.floor = floor;
  const double body_h = std::max(top - floor, 0.5);

  // Facing at the start (HumanML3D's rule: forward = up x across, across from the hips),
  // averaged over the first frames.
  Vec3 across(0, 0, 0);
  if (chains.size() >= 2 && chains[0].size() >= 2 && chains[1].size() >= 2) {
    const int r_hip = chains[0][1], l_hip = chains[1][1];
    for (int64_t t = 0; t < std::min<int64_t>(T, 10); ++t)
      across += joint(v, t, r_hip) - joint(v, t, l_hip);
  }
  across.y() = 0;
  if (across.norm() < 1e-6) across = Vec3(-1, 0, 0);
  across.normalize();
  const Vec3 forward = Vec3::UnitY().cross(across).normalized();
  // View direction from the target to the eye: in front, turned toward the body's right side
  // (the across vector points from the left hip to the right hip), raised.
  Vec3 dir_h = (forward * std::cos(kAzimuth) + across * std::sin(kAzimuth)).normalized();
  const Vec3 dir = dir_h * std::cos(kElevation) + Vec3::UnitY() * std::sin(kElevation);

  // Viewport: below the caption and above the footer.
  const int W = opt.width, H = opt.height;
  const int cap_h = v.caption_lines.empty()
                        ? margin
                        : margin + static_cast<int>(v.caption_lines.size()) * line_h + margin / 2;
  const double view_top = cap_h, view_bot = H - footer_h;
  const double view_h = std::max(view_bot - view_top, 32.0);
  const double focal = (H / 2.0) / std::tan(kFovY / 2.0);
  const double cx = W / 2.0, cy = (view_top + view_bot) / 2.0;
  // Keep ~6% free around the body (the head ring reaches past the head joint).
  const double half_w = 0.94 * (W / 2.0 - margin), half_h = 0.94 * (view_h / 2.0 - margin / 2.0);

  // The root path and a smoothed follow target.
  v.path.resize(T);
  std::vector<double> rx(T), rz(T);
  for (int64_t t = 0; t < T; ++t) {
    const Vec3 r = joint(v, t, 0);
    v.path[t] = Vec3(r.x(), floor, r.z());
    rx[t] = r.x();
    rz[t] = r.z();
  }
  const double target_y = floor + 0.45 * body_h;

  const int head = chains.size() > 2 && !chains[2].empty() ? chains[2].back() : 0;
  // Frames to fit (every joint of at most ~300 frames).
  const int64_t stride = std::max<int64_t>(1, T / 300);
  // Smallest distance at which every fitted joint projects inside the viewport.
  auto fits = [&](const std::vector<Vec3>& targets, double dist, double* du, double* dv) {
    double umin = 1e30, umax = -1e30, vmin = 1e30, vmax = -1e30;
    for (int64_t t = 0; t < T; t += stride) {
      const Vec3& tg = targets.size() == 1 ? targets[0] : targets[t];
      const Camera cam = look_at(tg, dir, dist, focal, 0, 0);
      for (int j = 0; j <= n_j; ++j) {
        // j == n_j: the top of the head ring, above the head joint.
        const Vec3 c = j < n_j ? cam.to_cam(joint(v, t, j))
                               : cam.to_cam(joint(v, t, head) + Vec3(0, 0.11, 0));
        if (c.z() < kNear) return false;
        const cv::Point2d p = cam.to_px(c);
        umin = std::min(umin, p.x);
        umax = std::max(umax, p.x);
        vmin = std::min(vmin, p.y);
        vmax = std::max(vmax, p.y);
      }
    }
    if (du) *du = (umin + umax) / 2;
    if (dv) *dv = (vmin + vmax) / 2;
    return std::max(umax, -umin) <= half_w && std::max(vmax, -vmin) <= half_h;
  };
  auto fit_dist = [&](const std::vector<Vec3>& targets) {
    double lo = 0.2, hi = 1.0;
    while (!fits(targets, hi, nullptr, nullptr) && hi < 1e4) hi *= 2;
    for (int it = 0; it < 30; ++it) {
      const double mid = (lo + hi) / 2;
      (fits(targets, mid, nullptr, nullptr) ? hi : lo) = mid;
    }
    return hi;
  };

  // Fixed: aim at the centre of all joints, then re-centre on the projected bounds.
  double xmin = 1e30, xmax = -1e30, zmin = 1e30, zmax = -1e30;
  for (int64_t i = 0; i < J.numel(); i += 3) {
    xmin = std::min(xmin, static_cast<double>(J.data[i]));
    xmax = std::max(xmax, static_cast<double>(J.data[i]));
    zmin = std::min(zmin, static_cast<double>(J.data[i + 2]));
    zmax = std::max(zmax, static_cast<double>(J.data[i + 2]));
  }
  std::vector<Vec3> fixed_target{Vec3((xmin + xmax) / 2, target_y, (zmin + zmax) / 2)};
  double fixed_dist = fit_dist(fixed_target);
  for (int it = 0; it < 2; ++it) {
    double du = 0, dv = 0;
    fits(fixed_target, fixed_dist, &du, &dv);
    const Camera cam = look_at(fixed_target[0], dir, fixed_dist, focal, 0, 0);
    // Shift the target along the camera's right and up axes by the off-centre amount.
    fixed_target[0] += (cam.rot.row(0).transpose() * du - cam.rot.row(1).transpose() * dv) *
                       (fixed_dist / focal);
    fixed_dist = fit_dist(fixed_target);
  }

  // Follow: a smoothed root (1 s triangle filter at 20 fps), fixed distance.
  const int radius = std::max(1, static_cast<int>(std::lround(opt.fps / 4)));
  const auto sx = smooth(rx, radius), sz = smooth(rz, radius);
  std::vector<Vec3> follow_targets(T);
  for (int64_t t = 0; t < T; ++t) follow_targets[t] = Vec3(sx[t], target_y, sz[t]);
  const double follow_dist = fit_dist(follow_targets);

  bool follow = opt.camera == CameraMode::kFollow;
  if (opt.camera == CameraMode::kAuto) follow = fixed_dist > 1.25 * follow_dist;

  v.cams.resize(T);
  for (int64_t t = 0; t < T; ++t)
    v.cams[t] = follow ? look_at(follow_targets[t], dir, follow_dist, focal, cx, cy)
                       : look_at(fixed_target[0], dir, fixed_dist, focal, cx, cy);
  v.cam_dist = follow ? follow_dist : fixed_dist;
  v.follow = follow;
  if (follow) v.targets = follow_targets;
  if (follow) {
    v.grid_center = Vec3(0, floor, 0);  // per frame: around the camera target (see draw_cell)
    v.grid_radius = std::max(2.5, 0.9 * follow_dist);
  } else {
    v.grid_center = Vec3((xmin + xmax) / 2, floor, (zmin + zmax) / 2);
    v.grid_radius =
        std::max(2.5, 0.5 * std::hypot(xmax - xmin, zmax - zmin) + 1.5);
  }

  // Edit masks per frame.
  v.edit.assign(T, 0);
  for (const auto& e : v.clip.edits) {
    uint8_t mask = 0;
    for (const auto& p : e.parts) mask |= static_cast<uint8_t>(1u << part_index(p));
    if (e.parts.empty()) mask = kAllParts;
    for (int64_t t = std::max<int64_t>(0, e.begin); t < std::min(e.end, T); ++t) v.edit[t] |= mask;
    if (mask && e.begin < T && e.end > e.begin) v.has_edits = true;
  }
}

void Renderer::Impl::draw_cell(const ClipView& v, int64_t t, cv::Mat& cell) {
  const int W = cell.cols, H = cell.rows;
  cell_bg.copyTo(cell);
  const Camera& cam = v.cams[t];
  const uint8_t edit = v.edit[t];
  const int n_j = v.skel->n_joints;

  // Ground grid: world-fixed lines that fade out with distance from the grid centre.
  const Vec3 centre = v.follow ? Vec3(v.targets[t].x(), v.floor, v.targets[t].z()) : v.grid_center;
  const double R = v.grid_radius;
  const cv::Scalar bg_mid = mix(kBackgroundTop, kBackgroundBottom, 0.5);
  for (int axis = 0; axis < 2; ++axis) {
    const double c_along = axis == 0 ? centre.z() : centre.x();  // lines of constant x, then z
    const double c_across = axis == 0 ? centre.x() : centre.z();
    const double first = std::ceil((c_across - R) / kGridStep) * kGridStep;
    for (double q = first; q <= c_across + R; q += kGridStep) {
      const double s0 = std::floor((c_along - R) / kGridStep) * kGridStep;
      for (double s = s0; s < c_along + R; s += kGridStep) {
        const double s1 = s + kGridStep;
        const double mid = s + kGridStep / 2;
        const double d = std::hypot(q - c_across, mid - c_along) / R;
        if (d >= 1.0) continue;
        const double fade = d < 0.55 ? 0.0 : (d - 0.55) / 0.45;
        const cv::Scalar col = mix(kGridColor, bg_mid, fade * fade);
        const Vec3 a = axis == 0 ? Vec3(q, v.floor, s) : Vec3(s, v.floor, q);
        const Vec3 b = axis == 0 ? Vec3(q, v.floor, s1) : Vec3(s1, v.floor, q);
        line3d(cell, cam, a, b, col, 1);
      }
    }
  }

  // Root trajectory: the whole path faint, the travelled part dark, edited frames in colour.
  if (opt.trajectory) {
    const int path_px = std::max(1, bone_px / 2);
    for (int64_t k = 0; k + 1 < v.n_frames; ++k) {
      const bool past = k < t;
      const bool edited = (v.edit[k] & 1u) && (v.edit[k + 1] & 1u);
      const cv::Scalar col = edited ? (past ? kEditColor : mix(kEditColor, bg_mid, 0.6))
                                    : (past ? kPathPast : kPathFuture);
      line3d(cell, cam, v.path[k], v.path[k + 1], col, past ? path_px : 1);
    }
  }

  // Shadow: the skeleton flattened onto the floor.
  for (const auto& chain : v.skel->chains)
    for (size_t i = 0; i + 1 < chain.size(); ++i) {
      Vec3 a = joint(v, t, chain[i]), b = joint(v, t, chain[i + 1]);
      a.y() = b.y() = v.floor;
      line3d(cell, cam, a, b, kShadowColor, bone_px);
    }

  // Bones, far to near, with perspective thickness.
  cam_joints.resize(n_j);
  for (int j = 0; j < n_j; ++j) cam_joints[j] = cam.to_cam(joint(v, t, j));
  bones.clear();
  const auto& chains = v.skel->chains;
  for (size_t c = 0; c < chains.size(); ++c)
    for (size_t i = 0; i + 1 < chains[c].size(); ++i) {
      const Vec3& a = cam_joints[chains[c][i]];
      const Vec3& b = cam_joints[chains[c][i + 1]];
      if (a.z() < kNear || b.z() < kNear) continue;
      bones.push_back({(a.z() + b.z()) / 2, static_cast<int>(c), cam.to_px(a), cam.to_px(b),
                       a.z(), b.z()});
    }
  std::sort(bones.begin(), bones.end(),
            [](const Bone& x, const Bone& y) { return x.depth > y.depth; });
  for (const Bone& b : bones) {
    const bool edited = edit & (1u << (b.chain + 1));
    const cv::Scalar col = edited ? kEditChainColors[b.chain % 5] : kChainColors[b.chain % 5];
    const int th = std::clamp(static_cast<int>(std::lround(bone_px * v.cam_dist / b.depth)), 1,
                              4 * bone_px);
    cv::line(cell, fixed_pt(b.a), fixed_pt(b.b), col, th, cv::LINE_AA, kShift);
    const cv::Scalar dot = col * 0.6;
    const int r = std::max(1, static_cast<int>(std::lround(0.75 * th)));
    cv::circle(cell, fixed_pt(b.a), r << kShift, dot, cv::FILLED, cv::LINE_AA, kShift);
    cv::circle(cell, fixed_pt(b.b), r << kShift, dot, cv::FILLED, cv::LINE_AA, kShift);
  }
  // Head: a ring around the last joint of the spine chain.
  if (chains.size() > 2 && !chains[2].empty()) {
    const Vec3& h = cam_joints[chains[2].back()];
    if (h.z() > kNear) {
      const bool edited = edit & (1u << 3);
      const double r = cam.focal * 0.09 / h.z();
      cv::circle(cell, fixed_pt(cam.to_px(h)), static_cast<int>(r * (1 << kShift)),
                 edited ? kEditColor : kChainColors[2], std::max(1, bone_px / 2), cv::LINE_AA,
                 kShift);
    }
  }

  // Caption.
  int y = margin;
  for (const auto& line : v.caption_lines) {
    y += line_h;
    cv::putText(cell, line, {margin, y - line_h / 4}, kFont, text_scale, kTextColor, text_thick,
                cv::LINE_AA);
  }

  // Footer: frame counter, edit marker, legend, name; a timeline bar at the very bottom.
  const double small = text_scale * 0.85;
  const int base_y = H - footer_h / 2 + 1;
  const std::string counter = fmt::format("{}/{}", t + 1, v.n_frames);
  int bl = 0;
  cv::putText(cell, counter, {margin, base_y}, kFont, small, kTextColor, text_thick, cv::LINE_AA);
  int x = margin + cv::getTextSize(counter, kFont, small, text_thick, &bl).width + margin;
  if (edit) {
    cv::putText(cell, "edited", {x, base_y}, kFont, small, kEditColor, text_thick, cv::LINE_AA);
    x += cv::getTextSize("edited", kFont, small, text_thick, &bl).width + margin;
  }
  // Legend "L R": the colours of the two legs.
  const int legend_w = cv::getTextSize("L R", kFont, small, text_thick, &bl).width;
  const int lx = W - margin - legend_w;
  cv::putText(cell, "L", {lx, base_y}, kFont, small, kChainColors[1], text_thick + 1,
              cv::LINE_AA);
  cv::putText(cell, "R",
              {lx + cv::getTextSize("L ", kFont, small, text_thick, &bl).width, base_y}, kFont,
              small, kChainColors[0], text_thick + 1, cv::LINE_AA);
  if (!v.head_label.empty()) {
    const int avail = lx - margin - x;
    if (avail > 20) {
      const std::string name = truncate_to(v.head_label, small, text_thick, avail);
      const int w = cv::getTextSize(name, kFont, small, text_thick, &bl).width;
      cv::putText(cell, name, {lx - margin - w, base_y}, kFont, small, kDimText, text_thick,
                  cv::LINE_AA);
    }
  }
  const int bar_h = std::max(2, H / 160);
  const int bar_y = H - bar_h;
  cv::rectangle(cell, cv::Rect(0, bar_y, W, bar_h), cv::Scalar(215, 215, 215), cv::FILLED);
  if (v.has_edits) {
    for (int64_t k = 0; k < v.n_frames; ++k)
      if (v.edit[k]) {
        const int x0 = static_cast<int>(k * W / v.n_frames);
        const int x1 = static_cast<int>((k + 1) * W / v.n_frames);
        cv::rectangle(cell, cv::Rect(x0, bar_y, std::max(1, x1 - x0), bar_h),
                      mix(kEditColor, cv::Scalar(215, 215, 215), 0.5), cv::FILLED);
      }
  }
  const int prog = static_cast<int>((std::min(t, v.n_frames - 1) + 1) * W / v.n_frames);
  cv::rectangle(cell, cv::Rect(0, bar_y, prog, bar_h), edit ? kEditColor : kPathPast,
                cv::FILLED);
  // Cell border.
  cv::rectangle(cell, cv::Rect(0, 0, W, H), cv::Scalar(200, 200, 200), 1);
}

void Renderer::Impl::draw_title(cv::Mat& img) {
  if (title_h == 0) return;
  cv::Mat band = img(cv::Rect(0, 0, img.cols, title_h));
  band.setTo(cv::Scalar(60, 60, 60));
  const double scale = text_scale * 1.25;
  const int th = text_thick + 1;
  const std::string t = truncate_to(opt.title, scale, th, img.cols - 2 * margin);
  int bl = 0;
  const cv::Size sz = cv::getTextSize(t, kFont, scale, th, &bl);
  cv::putText(img, t, {(img.cols - sz.width) / 2, (title_h + sz.height) / 2}, kFont, scale,
              cv::Scalar(245, 245, 245), th, cv::LINE_AA);
}

// ---------------------------------------------------------------------------------------------

Renderer::Renderer(std::vector<RenderClip> clips, const RenderOptions& opt)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  opt.validate();
  m.opt = opt;
  m.grid = grid_shape(static_cast<int>(clips.size()), opt.rows, opt.cols);
  const int W = opt.width, H = opt.height;
  const int small_side = std::min(W, H);
  m.text_scale = std::max(0.35, 0.5 * W / 480.0);
  m.text_thick = W >= 900 ? 2 : 1;
  int bl = 0;
  const cv::Size tsz = cv::getTextSize("Ag", kFont, m.text_scale, m.text_thick, &bl);
  m.line_h = tsz.height + bl + std::max(3, tsz.height / 3);
  m.margin = std::max(4, small_side / 60);
  m.footer_h = m.line_h + m.margin + std::max(2, H / 160);
  m.bone_px = std::max(2, static_cast<int>(std::lround(small_side / 110.0)));
  m.title_h = opt.title.empty() ? 0 : std::max(24, m.line_h + 2 * m.margin + 4) / 2 * 2;

  m.views.resize(clips.size());
  for (size_t i = 0; i < clips.size(); ++i) {
    check_render_clip(clips[i]);
    ClipView& v = m.views[i];
    v.clip = std::move(clips[i]);
    v.skel = &skeleton_of(v.clip);
    v.n_frames = v.clip.joints.dim(0);
    v.head_label = v.clip.name;
    if (!v.clip.caption.empty())
      v.caption_lines =
          wrap_text(v.clip.caption, m.text_scale, m.text_thick, W - 2 * m.margin, 3);
    m.setup_clip(v);
    m.n_frames = std::max(m.n_frames, v.n_frames);
  }
  m.bones.reserve(64);
  m.cell_bg.create(H, W, CV_8UC3);
  for (int y = 0; y < H; ++y)
    m.cell_bg.row(y).setTo(mix(kBackgroundTop, kBackgroundBottom, static_cast<double>(y) / H));
}

namespace {
// Video frames stay below 8192 pixels on a side (H.264 level limits, memory).
void check_video_size(const RenderOptions& opt, const GridShape& grid) {
  constexpr int64_t kMaxSide = 8192;
  if (static_cast<int64_t>(grid.cols) * opt.width > kMaxSide ||
      static_cast<int64_t>(grid.rows) * opt.height > kMaxSide)
    throw Error(fmt::format(
        "a {}x{} grid of {}x{} cells is {}x{} pixels, more than {} on a side; render fewer "
        "clips or smaller cells",
        grid.rows, grid.cols, opt.width, opt.height,
        static_cast<int64_t>(grid.cols) * opt.width,
        static_cast<int64_t>(grid.rows) * opt.height, kMaxSide));
}
}  // namespace

Renderer::~Renderer() = default;

int64_t Renderer::n_frames() const { return impl_->n_frames; }
int Renderer::n_clips() const { return static_cast<int>(impl_->views.size()); }
GridShape Renderer::grid() const { return impl_->grid; }
int Renderer::frame_width() const { return impl_->grid.cols * impl_->opt.width; }
int Renderer::frame_height() const {
  return impl_->title_h + impl_->grid.rows * impl_->opt.height;
}

namespace {
void draw_grid_frame(Renderer::Impl& m, int64_t t, cv::Mat& img) {
  img.setTo(cv::Scalar(255, 255, 255));
  m.draw_title(img);
  const int W = m.opt.width, H = m.opt.height;
  for (size_t i = 0; i < m.views.size(); ++i) {
    const int r = static_cast<int>(i) / m.grid.cols, c = static_cast<int>(i) % m.grid.cols;
    cv::Mat cell = img(cv::Rect(c * W, m.title_h + r * H, W, H));
    const ClipView& v = m.views[i];
    m.draw_cell(v, std::min(t, v.n_frames - 1), cell);
  }
}

void to_image(const cv::Mat& m, Image* out) {
  out->shape = {m.rows, m.cols, 3};
  out->data.resize(static_cast<size_t>(m.rows) * m.cols * 3);
  cv::Mat dst(m.rows, m.cols, CV_8UC3, out->data.data());
  m.copyTo(dst);
}
}  // namespace

void Renderer::draw_frame(int64_t t, Image* out) {
  Impl& m = *impl_;
  if (t < 0 || t >= m.n_frames)
    throw Error(fmt::format("frame {} out of range [0, {})", t, m.n_frames));
  check_video_size(m.opt, m.grid);
  m.canvas.create(frame_height(), frame_width(), CV_8UC3);
  draw_grid_frame(m, t, m.canvas);
  to_image(m.canvas, out);
}

void Renderer::draw_filmstrip(Image* out) {
  Impl& m = *impl_;
  const int N = m.opt.filmstrip_frames, W = m.opt.width, H = m.opt.height;
  if (static_cast<int64_t>(N) * W > 32768 || static_cast<int64_t>(m.views.size()) * H > 32768)
    throw Error(fmt::format("a filmstrip of {} clips x {} frames of {}x{} is too large (over "
                            "32768 pixels on a side)",
                            m.views.size(), N, W, H));
  cv::Mat img(m.title_h + static_cast<int>(m.views.size()) * H, N * W, CV_8UC3,
              cv::Scalar(255, 255, 255));
  m.draw_title(img);
  for (size_t i = 0; i < m.views.size(); ++i) {
    const ClipView& v = m.views[i];
    for (int k = 0; k < N; ++k) {
      const int64_t t = N == 1 ? (v.n_frames - 1) / 2
                               : static_cast<int64_t>(std::llround(
                                     static_cast<double>(k) * (v.n_frames - 1) / (N - 1)));
      cv::Mat cell = img(cv::Rect(k * W, m.title_h + static_cast<int>(i) * H, W, H));
      m.draw_cell(v, t, cell);
    }
  }
  to_image(img, out);
}

void Renderer::write_video(const std::string& path) {
  Impl& m = *impl_;
  check_render_output(path);
  check_video_size(m.opt, m.grid);
  TempPath tmp(path);
  const cv::Size size(frame_width(), frame_height());
  // libav prints its own errors (a file cut by a full disk: "moov atom not found"); the checks
  // below report them in one line. OpenCV reads this once, at its first FFmpeg call; a value the
  // user set stays.
  setenv("OPENCV_FFMPEG_LOGLEVEL", "-8", 0);  // AV_LOG_QUIET
  std::unique_ptr<FrameSink> sink;
  if (m.opt.encoder != VideoEncoder::kFfmpeg) {
    auto cv_sink = std::make_unique<OpenCvSink>();
    if (cv_sink->open(tmp.path(), m.opt.fps, size))
      sink = std::move(cv_sink);
    else if (m.opt.encoder == VideoEncoder::kOpenCV)
      throw Error(fmt::format(
          "'{}': OpenCV's FFmpeg backend cannot write H.264 ('avc1') here; try the ffmpeg "
          "encoder",
          path));
  }
  if (!sink) {
    if (!has_ffmpeg_binary())
      throw Error(fmt::format(
          "'{}': no H.264 encoder: OpenCV cannot write 'avc1' and there is no ffmpeg binary",
          path));
    sink = std::make_unique<FfmpegSink>(tmp.path(), m.opt.fps, size);
  }
  m.canvas.create(size, CV_8UC3);
  for (int64_t t = 0; t < m.n_frames; ++t) {
    draw_grid_frame(m, t, m.canvas);
    sink->write(m.canvas);
  }
  sink->close();
  // Check what the encoder left before replacing the output.
  cv::VideoCapture cap(tmp.path(), cv::CAP_FFMPEG);
  if (!cap.isOpened())
    throw Error(fmt::format("'{}': the encoder wrote no readable video (disk full?)", path));
  const auto n = static_cast<int64_t>(cap.get(cv::CAP_PROP_FRAME_COUNT));
  cap.release();
  if (n != m.n_frames)
    throw Error(
        fmt::format("'{}': the encoder wrote {} frames, expected {}", path, n, m.n_frames));
  tmp.rename_to(path);
}

void Renderer::write_filmstrip(const std::string& path) {
  check_render_output(path);
  Image img;
  draw_filmstrip(&img);
  const cv::Mat m(static_cast<int>(img.dim(0)), static_cast<int>(img.dim(1)), CV_8UC3,
                  img.data.data());
  std::vector<uint8_t> png;
  if (!cv::imencode(".png", m, png)) throw Error(fmt::format("'{}': PNG encoding failed", path));
  write_file_atomic(path, png.data(), png.size());
}

void check_render_output(const std::string& path) {
  if (is_std_stream(path))
    throw Error("cannot render to standard output: give an output file with -o OUT.mp4|OUT.png");
  const std::string ext = file_extension(path);
  if (ext != ".mp4" && ext != ".png")
    throw Error(fmt::format("'{}': unknown output extension '{}' (expected .mp4 or .png)", path,
                            ext));
  namespace fs = std::filesystem;
  const fs::path dir = fs::path(path).parent_path();
  std::error_code ec;
  if (!dir.empty() && !fs::is_directory(dir, ec))
    throw Error(fmt::format("'{}': no such folder '{}'", path, dir.string()));
}

int64_t render_to_file(std::vector<RenderClip> clips, const RenderOptions& opt,
                       const std::string& path) {
  check_render_output(path);
  Renderer r(std::move(clips), opt);
  if (file_extension(path) == ".png") {
    r.write_filmstrip(path);
    return opt.filmstrip_frames;
  }
  r.write_video(path);
  return r.n_frames();
}

}  // namespace motion

#include "motion/render/render.h"

#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <string>

#include "motion/core/error.h"
#include "motion/io/npy.h"
#include "test_data.h"

using motion::FloatArray;
using motion::Image;
using motion::RenderClip;
using motion::RenderOptions;
using motion::Renderer;
namespace fs = std::filesystem;

namespace {

// A procedural walk of the 22-joint HumanML3D skeleton: Y up, facing +Z, left side at +X,
// striding forward at 1 m/s with swinging legs and arms. Joint order as in Skeleton::t2m().
FloatArray procedural_walk(int n_frames, double fps = 20.0) {
  FloatArray j({n_frames, 22, 3});
  for (int t = 0; t < n_frames; ++t) {
    const double s = t / fps;
    const double phase = 2 * M_PI * 1.0 * s;
    const double z0 = 1.0 * s;
    auto set = [&](int k, double x, double y, double z) {
      float* p = j.ptr() + (t * 22 + k) * 3;
      p[0] = static_cast<float>(x);
      p[1] = static_cast<float>(y);
      p[2] = static_cast<float>(z0 + z);
    };
    const double hip_y = 0.92 + 0.02 * std::cos(2 * phase);
    set(0, 0, hip_y, 0);
    // Legs: hip -> knee -> ankle -> foot, swinging in the sagittal plane.
    for (int side = 0; side < 2; ++side) {  // 0 = left (+x), 1 = right (-x)
      const double x = side == 0 ? 0.1 : -0.1;
      const double a = 0.45 * std::sin(phase + (side ? M_PI : 0.0));
      const double knee_bend = 0.3 * std::max(0.0, std::sin(phase + (side ? M_PI : 0.0) + 1.2));
      const int hip = side ? 2 : 1, knee = side ? 5 : 4, ankle = side ? 8 : 7, foot = side ? 11 : 10;
      const double ky = hip_y - 0.06 - 0.4 * std::cos(a), kz = 0.4 * std::sin(a);
      const double ay = ky - 0.42 * std::cos(a - knee_bend), az = kz + 0.42 * std::sin(a - knee_bend);
      set(hip, x, hip_y - 0.06, 0);
      set(knee, x, ky, kz);
      set(ankle, x, std::max(0.08, ay), az);
      set(foot, x, std::max(0.0, ay - 0.06), az + 0.14);
    }
    // Spine and head.
    set(3, 0, hip_y + 0.12, -0.01);
    set(6, 0, hip_y + 0.26, -0.01);
    set(9, 0, hip_y + 0.32, 0.0);
    set(12, 0, hip_y + 0.54, 0.01);
    set(15, 0, hip_y + 0.66, 0.03);
    // Arms: collar -> shoulder -> elbow -> wrist, swinging against the legs.
    for (int side = 0; side < 2; ++side) {
      const double x = side == 0 ? 1.0 : -1.0;
      const double a = 0.35 * std::sin(phase + (side ? 0.0 : M_PI));
      const int collar = side ? 14 : 13, shoulder = side ? 17 : 16, elbow = side ? 19 : 18,
                wrist = side ? 21 : 20;
      const double sy = hip_y + 0.45;
      set(collar, 0.08 * x, hip_y + 0.42, 0);
      set(shoulder, 0.18 * x, sy, 0);
      set(elbow, 0.2 * x, sy - 0.27 * std::cos(a), 0.27 * std::sin(a));
      set(wrist, 0.21 * x, sy - 0.27 * std::cos(a) - 0.25 * std::cos(1.5 * a),
          0.27 * std::sin(a) + 0.25 * std::sin(1.5 * a) + 0.05);
    }
  }
  return j;
}

RenderClip walk_clip(int n_frames, const std::string& name = "walk") {
  RenderClip c;
  c.name = name;
  c.joints = procedural_walk(n_frames);
  c.caption = "a person walks forward at a steady pace";
  return c;
}

RenderOptions small_opts(int w = 128, int h = 96) {
  RenderOptions o;
  o.width = w;
  o.height = h;
  return o;
}

cv::Mat as_mat(const Image& img) {
  return cv::Mat(static_cast<int>(img.dim(0)), static_cast<int>(img.dim(1)), CV_8UC3,
                 const_cast<uint8_t*>(img.data.data()));
}

// Pixels within `tol` (per channel) of a BGR colour, in the rectangle r.
int count_color(const Image& img, cv::Rect r, cv::Vec3b bgr, int tol) {
  const cv::Mat m = as_mat(img)(r);
  int n = 0;
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x) {
      const cv::Vec3b p = m.at<cv::Vec3b>(y, x);
      if (std::abs(p[0] - bgr[0]) <= tol && std::abs(p[1] - bgr[1]) <= tol &&
          std::abs(p[2] - bgr[2]) <= tol)
        ++n;
    }
  return n;
}

// Rows from the first to the last that hold a pixel of the colour (0 when none).
int color_height(const Image& img, cv::Rect r, cv::Vec3b bgr, int tol) {
  int top = -1, bottom = -1;
  for (int y = r.y; y < r.y + r.height; ++y)
    if (count_color(img, cv::Rect(r.x, y, r.width, 1), bgr, tol) > 0) {
      if (top < 0) top = y;
      bottom = y;
    }
  return top < 0 ? 0 : bottom - top + 1;
}

const cv::Vec3b kRightLeg{40, 40, 215}, kLeftLeg{205, 95, 25}, kEdit{200, 20, 200};
const cv::Vec3b kEditRight{150, 0, 160}, kEditLeft{235, 130, 240};

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

bool have_tool(const std::string& name) {
  return std::system(("command -v " + name + " >/dev/null 2>&1").c_str()) == 0;
}

// ffprobe's "codec_name,width,height,nb_frames" of the first video stream, or "" on failure.
std::string probe(const std::string& path, const std::string& dir) {
  const std::string out = dir + "/probe.txt";
  const std::string cmd = "ffprobe -v error -select_streams v:0 -show_entries "
                          "stream=codec_name,pix_fmt,width,height,nb_frames -of csv=p=0 '" +
                          path + "' > '" + out + "' 2>&1";
  if (std::system(cmd.c_str()) != 0) return "";
  std::string s = read_text(out);
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r')) s.pop_back();
  return s;
}

}  // namespace

TEST_CASE("grid_shape picks the most square layout", "[render]") {
  auto g = [](int n, int r = 0, int c = 0) {
    const auto s = motion::grid_shape(n, r, c);
    return std::to_string(s.rows) + "x" + std::to_string(s.cols);
  };
  CHECK(g(1) == "1x1");
  CHECK(g(2) == "1x2");
  CHECK(g(3) == "2x2");
  CHECK(g(4) == "2x2");
  CHECK(g(5) == "2x3");
  CHECK(g(9) == "3x3");
  CHECK(g(10) == "3x4");
  CHECK(g(3, 3, 1) == "3x1");
  CHECK_THROWS_WITH(motion::grid_shape(7, 2, 3), "grid 2x3 has 6 cells for 7 clips");
  CHECK_THROWS_WITH(motion::grid_shape(0, 0, 0), "nothing to render: no clips");
}

TEST_CASE("parse_size and parse_grid accept WxH and reject the rest", "[render]") {
  int w = 0, h = 0;
  motion::parse_size("320x240", &w, &h);
  CHECK(w == 320);
  CHECK(h == 240);
  CHECK_THROWS_WITH(motion::parse_size("320", &w, &h),
                    "bad size '320': expected WIDTHxHEIGHT, e.g. 480x480");
  CHECK_THROWS_AS(motion::parse_size("x240", &w, &h), motion::Error);
  CHECK_THROWS_AS(motion::parse_size("-3x240", &w, &h), motion::Error);
  CHECK_THROWS_AS(motion::parse_size("12345678x2", &w, &h), motion::Error);
  int r = -1, c = -1;
  motion::parse_grid("auto", &r, &c);
  CHECK((r == 0 && c == 0));
  motion::parse_grid("2x3", &r, &c);
  CHECK((r == 2 && c == 3));
  CHECK_THROWS_WITH(motion::parse_grid("0x3", &r, &c),
                    "bad grid '0x3': expected 'auto' or ROWSxCOLS, e.g. 2x3");
  CHECK_THROWS_AS(motion::parse_grid("two", &r, &c), motion::Error);
  CHECK(motion::parse_camera_mode("follow") == motion::CameraMode::kFollow);
  CHECK_THROWS_WITH(motion::parse_camera_mode("orbit"),
                    "unknown camera mode 'orbit' (expected auto, follow or fixed)");
  CHECK_THROWS_WITH(motion::parse_video_encoder("vp9"),
                    "unknown video encoder 'vp9' (expected auto, opencv or ffmpeg)");
}

TEST_CASE("RenderOptions validate each rule", "[render]") {
  CHECK_NOTHROW(RenderOptions{}.validate());
  RenderOptions o;
  o.width = 481;
  CHECK_THROWS_WITH(o.validate(), "render size 481x480: width and height must be even and in 96..4096");
  o = {};
  o.height = 64;
  CHECK_THROWS_AS(o.validate(), motion::Error);
  o = {};
  o.fps = 0;
  CHECK_THROWS_WITH(o.validate(), "render fps 0: expected a value in (0, 240]");
  o = {};
  o.fps = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_AS(o.validate(), motion::Error);
  o = {};
  o.rows = 2;
  CHECK_THROWS_WITH(o.validate(), "render grid 2x0: expected both >= 1, or both 0 (auto)");
  o = {};
  o.filmstrip_frames = 0;
  CHECK_THROWS_WITH(o.validate(), "filmstrip frames 0: expected 1..64");
}

TEST_CASE("check_render_clip rejects bad joints", "[render]") {
  RenderClip c = walk_clip(4, "bad");
  CHECK_NOTHROW(motion::check_render_clip(c));
  c.joints = FloatArray({5, 21, 2});
  CHECK_THROWS_WITH(motion::check_render_clip(c),
                    "clip 'bad': expected joints (T >= 1, J, 3), got (5, 21, 2)");
  c.joints = FloatArray({5, 20, 3});
  CHECK_THROWS_WITH(motion::check_render_clip(c),
                    Catch::StartsWith("clip 'bad': ") && Catch::Contains("20"));
  c.joints = FloatArray({0, 22, 3});
  CHECK_THROWS_AS(motion::check_render_clip(c), motion::Error);
  c = walk_clip(4, "nan");
  c.joints.data[(2 * 22 + 5) * 3 + 1] = std::numeric_limits<float>::quiet_NaN();
  CHECK_THROWS_WITH(motion::check_render_clip(c),
                    "clip 'nan': joint value nan at frame 2, joint 5, axis y");
  c = walk_clip(4, "e");
  c.edits.push_back({1, 3, {"Tail"}});
  CHECK_THROWS_WITH(motion::check_render_clip(c),
                    Catch::StartsWith("clip 'e': unknown edited part 'Tail'"));
  c.edits = {{3, 1, {}}};
  CHECK_THROWS_WITH(motion::check_render_clip(c), "clip 'e': bad edit range [3, 1)");
}

TEST_CASE("clip_from_record takes joints and features and rejects the rest", "[render]") {
  motion::Record r;
  r.kind = motion::RecordKind::kJoints;
  r.name = "000001";
  r.captions = {"a person walks", "someone strolls"};
  r.meta["edits"] = {{{"frames", {2, 5}}, {"parts", {"R_Arm"}}}};
  r.payload = motion::make_npy(procedural_walk(8));
  const RenderClip c = motion::clip_from_record(r);
  CHECK(c.name == "000001");
  CHECK(c.caption == "a person walks");
  CHECK(c.joints.shape == motion::Shape{8, 22, 3});
  REQUIRE(c.edits.size() == 1);
  CHECK(c.edits[0].begin == 2);
  CHECK(c.edits[0].end == 5);
  CHECK(c.edits[0].parts == std::vector<std::string>{"R_Arm"});
  r.meta["editor"] = {{"model", "m"}, {"seed", 1}, {"caption", "a person claps"}};
  CHECK(motion::clip_from_record(r).caption == "a person walks / edit: a person claps");
  r.meta["editor"]["caption"] = "a person walks";
  CHECK(motion::clip_from_record(r).caption == "a person walks");
  r.captions.clear();
  r.meta["editor"]["caption"] = "a person claps";
  CHECK(motion::clip_from_record(r).caption == "edit: a person claps");
  r.captions = {"a person walks", "someone strolls"};
  r.meta.erase("editor");

  r.payload = motion::make_npy(FloatArray({6, 21, 2}));
  CHECK_THROWS_WITH(motion::clip_from_record(r),
                    "record '000001': expected joints (T, 22, 3) or features (T, 263), got "
                    "(6, 21, 2)");
  r.kind = motion::RecordKind::kFeatures;
  r.meta = nlohmann::json::object();
  r.payload = motion::make_npy(FloatArray({6, 262}));
  CHECK_THROWS_WITH(motion::clip_from_record(r), Catch::Contains("got (6, 262)"));
  FloatArray f({6, 263});
  r.payload = motion::make_npy(f);
  r.meta["normalized"] = true;
  CHECK_THROWS_WITH(motion::clip_from_record(r), Catch::Contains("features are normalized"));
  r.meta = nlohmann::json::object();
  f.data[263 * 2 + 7] = std::numeric_limits<float>::infinity();
  r.payload = motion::make_npy(f);
  CHECK_THROWS_WITH(motion::clip_from_record(r),
                    "record '000001': feature value inf at frame 2, dim 7");
  r.kind = motion::RecordKind::kTokens;
  r.payload = motion::make_npy(motion::Array<int32_t>({6, 4}));
  CHECK_THROWS_WITH(motion::clip_from_record(r),
                    "record '000001': cannot render a 'tokens' record (expected joints or "
                    "features)");
}

TEST_CASE("clip_from_record recovers joints from features", "[render][data]") {
  const std::string feats = bipo_test::data_path("humanml3d-samples/new_joint_vecs/012314.npy");
  const std::string joints = bipo_test::data_path("humanml3d-samples/new_joints/012314.npy");
  motion::Record r;
  r.kind = motion::RecordKind::kFeatures;
  r.name = "012314";
  r.payload = motion::read_npy(feats);
  const RenderClip c = motion::clip_from_record(r);
  const FloatArray want = motion::read_npy_f32(joints);
  REQUIRE(c.joints.shape == want.shape);
  double max_err = 0;
  for (int64_t i = 0; i < want.numel(); ++i)
    max_err = std::max(max_err, std::abs(static_cast<double>(c.joints.data[i] - want.data[i])));
  CHECK(max_err < 1e-4);
}

TEST_CASE("Renderer frame sizes follow the grid and the title band", "[render]") {
  std::vector<RenderClip> clips{walk_clip(10, "a"), walk_clip(6, "b"), walk_clip(3, "c")};
  RenderOptions o = small_opts(160, 120);
  {
    Renderer r(clips, o);
    CHECK(r.n_frames() == 10);
    CHECK(r.n_clips() == 3);
    CHECK(r.grid().rows == 2);
    CHECK(r.grid().cols == 2);
    CHECK(r.frame_width() == 320);
    CHECK(r.frame_height() == 240);
    Image img;
    r.draw_frame(9, &img);
    CHECK(img.shape == motion::Shape{240, 320, 3});
    CHECK_THROWS_WITH(r.draw_frame(10, &img), "frame 10 out of range [0, 10)");
  }
  o.rows = 1;
  o.cols = 3;
  o.title = "three walks";
  Renderer r(clips, o);
  CHECK(r.frame_width() == 480);
  CHECK(r.frame_height() > 120);
  CHECK(r.frame_height() % 2 == 0);
  Image img;
  r.draw_frame(0, &img);
  CHECK(img.dim(0) == r.frame_height());
  CHECK(img.dim(1) == 480);
  o.rows = 1;
  o.cols = 2;
  CHECK_THROWS_WITH(Renderer(clips, o), "grid 1x2 has 2 cells for 3 clips");
}

TEST_CASE("Renderer draws both sides in their colours and moves with the motion", "[render]") {
  Renderer r({walk_clip(20)}, small_opts(192, 192));
  Image a, b;
  r.draw_frame(0, &a);
  r.draw_frame(10, &b);
  const cv::Rect all(0, 0, 192, 150);  // above the footer (its legend is in the leg colours)
  CHECK(count_color(a, all, kRightLeg, 12) > 20);
  CHECK(count_color(a, all, kLeftLeg, 12) > 20);
  CHECK(count_color(a, all, kEdit, 40) == 0);
  CHECK(count_color(a, all, kEditLeft, 20) == 0);
  CHECK(a.data != b.data);
  // Drawing is deterministic.
  Image a2;
  r.draw_frame(0, &a2);
  CHECK(a.data == a2.data);
}

TEST_CASE("Renderer draws edited frames in the edit colour", "[render]") {
  RenderClip c = walk_clip(20);
  c.edits.push_back({5, 10, {"R_Leg", "l_leg"}});
  Renderer r({c}, small_opts(192, 192));
  const cv::Rect view(0, 0, 192, 150);  // above the footer and timeline
  auto n_edit = [&](const Image& img) {
    return count_color(img, view, kEdit, 12) + count_color(img, view, kEditRight, 12) +
           count_color(img, view, kEditLeft, 12);
  };
  Image before, inside, after;
  r.draw_frame(2, &before);
  r.draw_frame(7, &inside);
  r.draw_frame(15, &after);
  CHECK(n_edit(before) == 0);
  CHECK(n_edit(after) == 0);
  // Both legs are edited: each in its side's edit shade, and neither leg colour is left; the
  // arms keep theirs.
  CHECK(count_color(inside, view, kEditRight, 12) > 10);
  CHECK(count_color(inside, view, kEditLeft, 12) > 10);
  CHECK(count_color(inside, view, kRightLeg, 12) == 0);
  CHECK(count_color(inside, view, kLeftLeg, 12) == 0);
  CHECK(count_color(inside, view, cv::Vec3b(0, 140, 255), 12) > 0);
  // An edit with no parts covers the whole body (and the trajectory).
  c.edits = {{0, 20, {}}};
  Renderer all({c}, small_opts(192, 192));
  Image img;
  all.draw_frame(3, &img);
  CHECK(count_color(img, view, kRightLeg, 12) == 0);
  CHECK(count_color(img, view, cv::Vec3b(0, 140, 255), 12) == 0);
  CHECK(count_color(img, view, kEdit, 12) > 10);
  CHECK(n_edit(img) > 40);
}

TEST_CASE("Shorter clips hold their last frame in the grid", "[render]") {
  Renderer r({walk_clip(12, "long"), walk_clip(5, "short")}, small_opts(128, 96));
  REQUIRE(r.n_frames() == 12);
  Image f4, f11;
  r.draw_frame(4, &f4);
  r.draw_frame(11, &f11);
  const cv::Mat a = as_mat(f4), b = as_mat(f11);
  const cv::Rect right(128, 0, 128, 96), left(0, 0, 128, 96);
  CHECK(cv::norm(a(right), b(right), cv::NORM_INF) == 0);
  CHECK(cv::norm(a(left), b(left), cv::NORM_INF) > 0);
}

TEST_CASE("Both camera modes keep the body in view", "[render]") {
  // A long walk (8 m) toward a fixed and a following camera: the legs stay visible in the
  // first frame (the farthest from the fixed camera), and the follow camera shows them larger.
  RenderClip c = walk_clip(160);
  RenderOptions o = small_opts(160, 160);
  o.camera = motion::CameraMode::kFixed;
  Renderer fixed({c}, o);
  o.camera = motion::CameraMode::kFollow;
  Renderer follow({c}, o);
  Image a, b;
  fixed.draw_frame(0, &a);
  follow.draw_frame(0, &b);
  const cv::Rect all(0, 0, 160, 125);  // above the footer (its legend is in the leg colours)
  const int ha = color_height(a, all, kRightLeg, 12), hb = color_height(b, all, kRightLeg, 12);
  CHECK(ha > 0);
  CHECK(hb > 2 * ha);
  // Auto picks the follow camera for this long walk.
  o.camera = motion::CameraMode::kAuto;
  Renderer autocam({c}, o);
  Image d;
  autocam.draw_frame(0, &d);
  CHECK(d.data == b.data);
}

TEST_CASE("MP4 output is H.264 with the right frame count and size", "[render][video]") {
  const std::string dir = bipo_test::temp_dir("render_mp4");
  std::vector<motion::VideoEncoder> encoders{motion::VideoEncoder::kOpenCV};
  if (have_tool("ffmpeg")) encoders.push_back(motion::VideoEncoder::kFfmpeg);
  for (auto enc : encoders) {
    const std::string path =
        dir + (enc == motion::VideoEncoder::kOpenCV ? "/cv.mp4" : "/ff.mp4");
    RenderOptions o = small_opts(128, 96);
    o.encoder = enc;
    o.fps = 20;
    const int64_t n = motion::render_to_file({walk_clip(17), walk_clip(9)}, o, path);
    CHECK(n == 17);
    cv::VideoCapture cap(path, cv::CAP_FFMPEG);
    REQUIRE(cap.isOpened());
    CHECK(cap.get(cv::CAP_PROP_FRAME_WIDTH) == 256);
    CHECK(cap.get(cv::CAP_PROP_FRAME_HEIGHT) == 96);
    CHECK(cap.get(cv::CAP_PROP_FPS) == Approx(20.0));
    int decoded = 0;
    for (cv::Mat f; cap.read(f);) ++decoded;
    CHECK(decoded == 17);
    if (have_tool("ffprobe")) {
      CHECK(probe(path, dir) == "h264,256,96,yuv420p,17");
    } else {
      WARN("ffprobe not found: codec not checked");
    }
    // No temporary files are left beside the output.
    int n_files = 0;
    for (const auto& e : fs::directory_iterator(dir))
      if (e.path().filename().string().find(".tmp.") != std::string::npos) ++n_files;
    CHECK(n_files == 0);
  }
}

TEST_CASE("PNG filmstrip has one row per clip and N frames", "[render]") {
  const std::string dir = bipo_test::temp_dir("render_png");
  RenderOptions o = small_opts(128, 96);
  o.filmstrip_frames = 5;
  motion::render_to_file({walk_clip(30), walk_clip(12)}, o, dir + "/strip.png");
  const cv::Mat img = cv::imread(dir + "/strip.png", cv::IMREAD_UNCHANGED);
  REQUIRE(!img.empty());
  CHECK(img.cols == 5 * 128);
  CHECK(img.rows == 2 * 96);
  CHECK(img.channels() == 3);
  // The first and the last cell of a row show different frames.
  CHECK(cv::norm(img(cv::Rect(0, 0, 128, 96)), img(cv::Rect(512, 0, 128, 96)),
                 cv::NORM_INF) > 0);
  o.title = "strip";
  o.filmstrip_frames = 1;
  motion::render_to_file({walk_clip(30)}, o, dir + "/one.png");
  const cv::Mat one = cv::imread(dir + "/one.png");
  CHECK(one.cols == 128);
  CHECK(one.rows > 96);
}

TEST_CASE("Render errors leave no output behind", "[render]") {
  const std::string dir = bipo_test::temp_dir("render_errors");
  const RenderOptions o = small_opts();
  CHECK_THROWS_WITH(motion::render_to_file({walk_clip(4)}, o, dir + "/x.avi"),
                    "'" + dir + "/x.avi': unknown output extension '.avi' (expected .mp4 or .png)");
  CHECK_THROWS_WITH(motion::render_to_file({walk_clip(4)}, o, "-"),
                    Catch::StartsWith("cannot render to standard output"));
  CHECK_THROWS_WITH(motion::render_to_file({walk_clip(4)}, o, dir + "/nope/x.mp4"),
                    Catch::Contains("no such folder"));
  // A bad clip leaves an existing output untouched.
  const std::string keep = dir + "/keep.mp4";
  { std::ofstream(keep) << "old"; }
  RenderClip bad = walk_clip(4, "bad");
  bad.joints.data[0] = std::numeric_limits<float>::quiet_NaN();
  CHECK_THROWS_WITH(motion::render_to_file({walk_clip(4), bad}, o, keep),
                    Catch::StartsWith("clip 'bad': joint value nan at frame 0"));
  CHECK(read_text(keep) == "old");
  CHECK_THROWS_AS(motion::render_to_file({}, o, dir + "/empty.mp4"), motion::Error);
  int n_files = 0;
  for (const auto& e : fs::directory_iterator(dir)) (void)e, ++n_files;
  CHECK(n_files == 1);  // keep.mp4 only
}

TEST_CASE("Joints in millimetres render like joints in metres", "[render]") {
  RenderClip m = walk_clip(10), mm = walk_clip(10);
  for (float& x : mm.joints.data) x *= 1000.0f;
  Renderer a({m}, small_opts()), b({mm}, small_opts());
  Image ia, ib;
  a.draw_frame(5, &ia);
  b.draw_frame(5, &ib);
  // Equal up to float rounding of the scaled coordinates.
  CHECK(cv::norm(as_mat(ia), as_mat(ib), cv::NORM_L1) < 0.002 * 255 * ia.numel());
}

TEST_CASE("A one-frame clip gives a one-frame video", "[render][video]") {
  const std::string dir = bipo_test::temp_dir("render_one_frame");
  RenderClip c = walk_clip(1);
  c.edits.push_back({0, 100, {"Root"}});  // ranges past the end are clipped
  CHECK(motion::render_to_file({c}, small_opts(), dir + "/one.mp4") == 1);
  cv::VideoCapture cap(dir + "/one.mp4", cv::CAP_FFMPEG);
  REQUIRE(cap.isOpened());
  int decoded = 0;
  for (cv::Mat f; cap.read(f);) ++decoded;
  CHECK(decoded == 1);
}

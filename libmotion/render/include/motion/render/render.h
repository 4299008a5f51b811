// Headless skeleton rendering: H.264 MP4 videos and PNG filmstrips of joint motions.
//
// This is the separate target `motion_render` (it links OpenCV; libmotion itself does not).
// The scene is a perspective view from an elevated 3/4 angle in front of the body: a ground
// grid, the root trajectory on the ground, the skeleton's five kinematic chains in their own
// colours (right side warm, left side cool, spine grey), the caption and a frame counter.
// Frames that a clip's edit ranges cover draw the edited parts in the edit colours (magenta
// shades: right side deep, left side light, spine in between).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "motion/core/array.h"
#include "motion/core/record.h"
#include "motion/core/skeleton.h"

namespace motion {

// One motion to draw.
struct RenderClip {
  std::string name;                    // drawn in the cell; names the clip in errors
  // [T, J, 3], Y up, T >= 1; metres, or any power-of-ten unit (KIT-ML's millimetres): the
  // scene is scaled so that the legs measure about a metre.
  FloatArray joints;
  const Skeleton* skeleton = nullptr;  // nullptr: Skeleton::by_joint_count(J)
  std::string caption;                 // word-wrapped at the top of the cell
  // Half-open frame ranges [begin, end). Part names are the body parts of motion/parts.h
  // (Root, R_Leg, L_Leg, Backbone, R_Arm, L_Arm; any case); empty = the whole body.
  std::vector<EditRange> edits;
};

// Throws motion::Error("<what>: ...") unless the joints are [T >= 1, J, 3] with the skeleton's
// J (22 or 21), every value finite, and every edit part name is known. `what` names the clip in
// the message; empty = "clip '<name>'".
void check_render_clip(const RenderClip& clip, const std::string& what = "");

// A record of joints or unnormalized features (recovered to joints with recover_joints) as a
// clip: its first caption and meta["edits"]. An edited record (meta.editor.caption, written by
// motion-edit) shows both: "<first caption> / edit: <edit prompt>". Throws motion::Error
// naming the record for other kinds, normalized features and wrong shapes ("expected joints
// (T, 22, 3) or features (T, 263), got (10, 21, 2)"). `what` names the record in messages; empty = "record '<name>'".
RenderClip clip_from_record(const Record& record, const std::string& what = "");

enum class CameraMode {
  kAuto,    // kFixed when the whole trajectory fits in a view not much wider than kFollow's
  kFollow,  // tracks the (smoothed) root at a fixed distance
  kFixed,   // one camera that frames every joint of every frame
};
CameraMode parse_camera_mode(const std::string& s);  // "auto", "follow", "fixed"

enum class VideoEncoder {
  kAuto,    // OpenCV's FFmpeg backend ('avc1'), else the ffmpeg binary
  kOpenCV,  // cv::VideoWriter with the FFmpeg backend and fourcc 'avc1' (H.264)
  kFfmpeg,  // raw BGR frames piped into `ffmpeg -c:v libx264 -pix_fmt yuv420p`
};
VideoEncoder parse_video_encoder(const std::string& s);  // "auto", "opencv", "ffmpeg"

struct RenderOptions {
  int width = 480;   // one cell in pixels: even, 96..4096 (H.264 4:2:0 needs even sizes)
  int height = 480;  // one cell in pixels: even, 96..4096
  double fps = 20.0;  // video frame rate, (0, 240]
  int rows = 0, cols = 0;  // video grid; both 0 = automatic (see grid_shape)
  std::string title;       // drawn in a band above the grid when not empty
  CameraMode camera = CameraMode::kAuto;
  int filmstrip_frames = 8;  // PNG: evenly spaced frames per clip, 1..64
  bool trajectory = true;    // draw the root trajectory on the ground
  VideoEncoder encoder = VideoEncoder::kAuto;
  void validate() const;  // throws motion::Error naming the bad field and its value
};

// "WxH" ("480x480") -> width, height. Throws motion::Error quoting the text.
void parse_size(const std::string& spec, int* width, int* height);
// "auto" -> 0x0, "RxC" ("2x3") -> rows, cols (both >= 1). Throws motion::Error quoting the text.
void parse_grid(const std::string& spec, int* rows, int* cols);

struct GridShape {
  int rows = 1, cols = 1;
};
// The grid for n_clips cells: rows x cols as given (throws when it holds fewer than n_clips),
// or for 0x0 the most square layout, cols = ceil(sqrt(n)), rows = ceil(n / cols).
GridShape grid_shape(int n_clips, int rows, int cols);

// An 8-bit BGR image [H, W, 3], row-major.
using Image = Array<uint8_t>;

// Draws the frames of a grid of clips. Precomputes the cameras and captions; drawing a frame
// reuses the canvas and allocates nothing per frame.
class Renderer {
 public:
  // Validates the options and every clip (throws motion::Error).
  Renderer(std::vector<RenderClip> clips, const RenderOptions& opt);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  int64_t n_frames() const;  // frames of the longest clip; shorter clips hold their last frame
  int n_clips() const;
  GridShape grid() const;
  int frame_width() const;   // cols * width
  int frame_height() const;  // title band + rows * height

  // Frame t (0 <= t < n_frames()) of the whole grid. Video frames are at most 8192 pixels on
  // a side: draw_frame and write_video throw motion::Error for larger grids.
  void draw_frame(int64_t t, Image* out);
  // The PNG contact sheet: one row per clip, filmstrip_frames columns of evenly spaced frames
  // of that clip (first to last; the middle one for 1 frame), under the title band. At most
  // 32768 pixels on a side (throws).
  void draw_filmstrip(Image* out);

  // Writes the video (H.264 MP4) to `path` through a temporary file in the same folder that
  // is renamed on success; on failure nothing is left at `path`.
  void write_video(const std::string& path);
  // Writes draw_filmstrip() as a PNG, atomically.
  void write_filmstrip(const std::string& path);

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

// Renders to `path` by its extension: ".mp4" video or ".png" filmstrip. Throws motion::Error
// for any other extension, for "-" and on bad clips or options. Returns the frames written.
int64_t render_to_file(std::vector<RenderClip> clips, const RenderOptions& opt,
                       const std::string& path);
// Throws unless `path` ends in .mp4 or .png (checked before any work is done).
void check_render_output(const std::string& path);

}  // namespace motion

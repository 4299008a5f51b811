#include "motion/interchange/bvh.h"

#include <fmt/format.h>

#include <Eigen/Geometry>
#include <cmath>
#include <fstream>
#include <functional>
#include <sstream>

#include "motion/core/error.h"
#include "motion/interchange/bvh_rig.h"
#include "motion/io/file.h"

namespace motion {
namespace {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

constexpr double kDeg = M_PI / 180.0;

Mat3 axis_rot(char axis, double deg) {
  const Vec3 a = axis == 'X' ? Vec3::UnitX() : axis == 'Y' ? Vec3::UnitY() : Vec3::UnitZ();
  return Eigen::AngleAxisd(deg * kDeg, a).toRotationMatrix();
}

// Angles (degrees) with R = Rz(z) Rx(x) Ry(y), the solution nearest to `prev`.
Vec3 euler_zxy(const Mat3& r, const Vec3& prev) {
  const double sx = std::clamp(r(2, 1), -1.0, 1.0);
  double x = std::asin(sx);
  double y, z;
  if (std::abs(sx) < 1.0 - 1e-9) {
    y = std::atan2(-r(2, 0), r(2, 2));
    z = std::atan2(-r(0, 1), r(1, 1));
  } else {  // gimbal lock: keep z from the previous frame
    z = prev.z() * kDeg;
    const Mat3 rest = axis_rot('X', x / kDeg).transpose() * axis_rot('Z', z / kDeg).transpose() * r;
    y = std::atan2(rest(0, 2), rest(0, 0));
  }
  Vec3 a(x / kDeg, y / kDeg, z / kDeg);           // stored as (x, y, z)
  Vec3 b(180.0 - a.x(), a.y() + 180.0, a.z() + 180.0);  // the other solution
  auto unwrap = [&](Vec3 v) {
    for (int k = 0; k < 3; ++k) v[k] += 360.0 * std::round((prev[k] - v[k]) / 360.0);
    return v;
  };
  a = unwrap(a);
  b = unwrap(b);
  return (a - prev).squaredNorm() <= (b - prev).squaredNorm() ? a : b;
}

struct Tokenizer {
  Tokenizer(const std::string& text, const std::string& what) : s(text), what(what) {}
  const std::string& s;
  const std::string& what;
  size_t i = 0;
  int line = 1;

  void skip_ws() {
    while (i < s.size() && std::isspace(static_cast<unsigned char>(s[i]))) {
      if (s[i] == '\n') ++line;
      ++i;
    }
  }
  bool at_end() {
    skip_ws();
    return i >= s.size();
  }
  std::string word() {
    skip_ws();
    if (i >= s.size()) fail("unexpected end of file");
    const size_t b = i;
    while (i < s.size() && !std::isspace(static_cast<unsigned char>(s[i]))) ++i;
    return s.substr(b, i - b);
  }
  std::string rest_of_line() {
    while (i < s.size() && (s[i] == ' ' || s[i] == '\t')) ++i;
    const size_t b = i;
    while (i < s.size() && s[i] != '\n' && s[i] != '\r') ++i;
    std::string w = s.substr(b, i - b);
    while (!w.empty() && std::isspace(static_cast<unsigned char>(w.back()))) w.pop_back();
    if (w.empty()) fail("expected a joint name");
    return w;
  }
  void expect(const char* w) {
    const std::string got = word();
    if (got != w) fail(fmt::format("expected '{}', got '{}'", w, got));
  }
  double number() {
    const std::string w = word();
    char* end = nullptr;
    const double v = std::strtod(w.c_str(), &end);
    if (end == w.c_str() || *end != '\0') fail(fmt::format("expected a number, got '{}'", w));
    if (!std::isfinite(v)) fail(fmt::format("non-finite number '{}'", w));
    return v;
  }
  long integer() {
    const std::string w = word();
    char* end = nullptr;
    const long v = std::strtol(w.c_str(), &end, 10);
    if (end == w.c_str() || *end != '\0') fail(fmt::format("expected an integer, got '{}'", w));
    return v;
  }
  [[noreturn]] void fail(const std::string& msg) const {
    throw Error(fmt::format("{}: line {}: {}", what, line, msg));
  }
};

bool is_rotation(const std::string& c) { return c.size() == 9 && c.compare(1, 8, "rotation") == 0; }
bool is_position(const std::string& c) { return c.size() == 9 && c.compare(1, 8, "position") == 0; }

}  // namespace

int Bvh::n_channels() const {
  int n = 0;
  for (const auto& j : joints) n += static_cast<int>(j.channels.size());
  return n;
}

int Bvh::find(const std::string& name) const {
  for (size_t i = 0; i < joints.size(); ++i)
    if (joints[i].name == name) return static_cast<int>(i);
  return -1;
}

Bvh parse_bvh(const std::string& text, const std::string& what) {
  Tokenizer tk(text, what);
  Bvh bvh;
  bvh.source = what;
  tk.expect("HIERARCHY");
  int n_channels = 0;
  std::function<void(int)> parse_joint = [&](int parent) {
    BvhJoint j;
    j.parent = parent;
    j.name = tk.rest_of_line();
    tk.expect("{");
    tk.expect("OFFSET");
    for (int k = 0; k < 3; ++k) j.offset[k] = tk.number();
    const int idx = static_cast<int>(bvh.joints.size());
    std::string w = tk.word();
    if (w == "CHANNELS") {
      const long n = tk.integer();
      if (n < 0 || n > 6) tk.fail(fmt::format("joint '{}': {} channels (expected 0 to 6)", j.name, n));
      for (long c = 0; c < n; ++c) {
        std::string ch = tk.word();
        if (!is_rotation(ch) && !is_position(ch)) tk.fail(fmt::format("unknown channel '{}'", ch));
        if (ch[0] != 'X' && ch[0] != 'Y' && ch[0] != 'Z') tk.fail(fmt::format("unknown channel '{}'", ch));
        j.channels.push_back(ch);
      }
      w = tk.word();
    }
    j.channel_start = n_channels;
    n_channels += static_cast<int>(j.channels.size());
    bvh.joints.push_back(j);
    if (bvh.joints.size() > 10000) tk.fail("more than 10000 joints");
    while (w != "}") {
      if (w == "JOINT") {
        parse_joint(idx);
      } else if (w == "End") {
        tk.expect("Site");
        tk.expect("{");
        tk.expect("OFFSET");
        for (int k = 0; k < 3; ++k) bvh.joints[idx].end_offset[k] = tk.number();
        bvh.joints[idx].has_end_site = true;
        tk.expect("}");
      } else {
        tk.fail(fmt::format("expected JOINT, End Site or '}}' in joint '{}', got '{}'", bvh.joints[idx].name, w));
      }
      w = tk.word();
    }
  };
  std::string w = tk.word();
  while (w == "ROOT") {
    parse_joint(-1);
    w = tk.word();
  }
  if (bvh.joints.empty()) tk.fail("no ROOT joint");
  if (w != "MOTION") tk.fail(fmt::format("expected MOTION, got '{}'", w));
  tk.expect("Frames:");
  const long n_frames = tk.integer();
  if (n_frames < 0 || n_frames > 10'000'000) tk.fail(fmt::format("bad frame count {}", n_frames));
  tk.expect("Frame");
  tk.expect("Time:");
  bvh.frame_time = tk.number();
  if (!(bvh.frame_time > 0)) tk.fail(fmt::format("frame time must be > 0, got {}", bvh.frame_time));
  bvh.frames = DoubleArray({n_frames, n_channels});
  for (long f = 0; f < n_frames; ++f)
    for (int c = 0; c < n_channels; ++c) {
      if (tk.at_end())
        tk.fail(fmt::format("truncated motion: frame {} of {} has {} of {} values", f, n_frames, c, n_channels));
      bvh.frames.data[static_cast<size_t>(f * n_channels + c)] = tk.number();
    }
  if (!tk.at_end()) tk.fail(fmt::format("unexpected data after {} frames", n_frames));
  return bvh;
}

Bvh read_bvh(const std::string& path) {
  const auto bytes = read_file(path);
  return parse_bvh(std::string(bytes.begin(), bytes.end()), fmt::format("'{}'", path));
}

std::string format_bvh(const Bvh& bvh) {
  std::string out = "HIERARCHY\n";
  std::vector<std::vector<int>> ch(bvh.joints.size());
  for (size_t i = 0; i < bvh.joints.size(); ++i)
    if (bvh.joints[i].parent >= 0) ch[static_cast<size_t>(bvh.joints[i].parent)].push_back(static_cast<int>(i));
  std::function<void(int, int)> emit = [&](int j, int depth) {
    const std::string ind(static_cast<size_t>(depth) * 2, ' ');
    const auto& b = bvh.joints[j];
    out += fmt::format("{}{} {}\n{}{{\n", ind, b.parent < 0 ? "ROOT" : "JOINT", b.name, ind);
    out += fmt::format("{}  OFFSET {:.6f} {:.6f} {:.6f}\n", ind, b.offset.x(), b.offset.y(), b.offset.z());
    if (!b.channels.empty())
      out += fmt::format("{}  CHANNELS {} {}\n", ind, b.channels.size(), fmt::join(b.channels, " "));
    for (int c : ch[j]) emit(c, depth + 1);
    if (b.has_end_site)
      out += fmt::format("{}  End Site\n{}  {{\n{}    OFFSET {:.6f} {:.6f} {:.6f}\n{}  }}\n", ind, ind, ind,
                         b.end_offset.x(), b.end_offset.y(), b.end_offset.z(), ind);
    out += ind + "}\n";
  };
  for (size_t i = 0; i < bvh.joints.size(); ++i)
    if (bvh.joints[i].parent < 0) emit(static_cast<int>(i), 0);
  const int nc = bvh.n_channels();
  out += fmt::format("MOTION\nFrames: {}\nFrame Time: {:.8f}\n", bvh.n_frames(), bvh.frame_time);
  fmt::memory_buffer line;
  for (int64_t f = 0; f < bvh.n_frames(); ++f) {
    line.clear();
    for (int c = 0; c < nc; ++c)
      fmt::format_to(std::back_inserter(line), "{}{:.6f}", c ? " " : "", bvh.frames.data[static_cast<size_t>(f * nc + c)]);
    out.append(line.data(), line.size());
    out += '\n';
  }
  return out;
}

void write_bvh(const std::string& path, const Bvh& bvh) {
  const std::string text = format_bvh(bvh);
  write_file_atomic(path, text.data(), text.size());
}

void bvh_pose(const Bvh& bvh, int64_t t, std::vector<Mat3>& g, std::vector<Vec3>& p) {
  const size_t nj = bvh.joints.size();
  g.resize(nj);
  p.resize(nj);
  const double* row = bvh.frames.ptr() + t * bvh.n_channels();
  for (size_t j = 0; j < nj; ++j) {
    const auto& b = bvh.joints[j];
    Vec3 tr = b.offset;
    Mat3 r = Mat3::Identity();
    for (size_t c = 0; c < b.channels.size(); ++c) {
      const std::string& name = b.channels[c];
      const double v = row[b.channel_start + static_cast<int>(c)];
      if (is_position(name))
        tr[name[0] - 'X'] = v;
      else
        r = r * axis_rot(name[0], v);
    }
    if (b.parent < 0) {
      g[j] = r;
      p[j] = tr;
    } else {
      const size_t q = static_cast<size_t>(b.parent);
      g[j] = g[q] * r;
      p[j] = p[q] + g[q] * tr;
    }
  }
}

DoubleArray bvh_positions(const Bvh& bvh) {
  const int64_t nt = bvh.n_frames();
  const int64_t nj = static_cast<int64_t>(bvh.joints.size());
  DoubleArray out({nt, nj, 3});
  std::vector<Mat3> g;
  std::vector<Vec3> p;
  for (int64_t t = 0; t < nt; ++t) {
    bvh_pose(bvh, t, g, p);
    for (int64_t j = 0; j < nj; ++j)
      for (int k = 0; k < 3; ++k)
        out.data[static_cast<size_t>((t * nj + j) * 3 + k)] = p[static_cast<size_t>(j)][k];
  }
  return out;
}

void BvhExportOptions::validate() const {
  if (fps < 0 || !std::isfinite(fps)) throw Error(fmt::format("BVH export: fps must be >= 0, got {}", fps));
  if (!(units_scale > 0)) throw Error(fmt::format("BVH export: units scale must be > 0, got {}", units_scale));
}

DoubleArray resample_positions(const DoubleArray& joints, double fps_in, double fps_out) {
  if (!(fps_in > 0) || !(fps_out > 0))
    throw Error(fmt::format("resample: frame rates must be > 0, got {} -> {}", fps_in, fps_out));
  const int64_t nt = joints.dim(0);
  const int64_t row = joints.numel() / std::max<int64_t>(nt, 1);
  if (std::abs(fps_in - fps_out) < 1e-9 || nt < 2) return joints;
  const double duration = static_cast<double>(nt - 1) / fps_in;
  const int64_t n_out = static_cast<int64_t>(std::floor(duration * fps_out + 1e-9)) + 1;
  Shape shape = joints.shape;
  shape[0] = n_out;
  DoubleArray out(shape);
  for (int64_t k = 0; k < n_out; ++k) {
    const double src = static_cast<double>(k) * fps_in / fps_out;
    const int64_t a = std::min<int64_t>(static_cast<int64_t>(std::floor(src)), nt - 1);
    const int64_t b = std::min<int64_t>(a + 1, nt - 1);
    const double w = src - static_cast<double>(a);
    for (int64_t i = 0; i < row; ++i)
      out.data[static_cast<size_t>(k * row + i)] =
          (1 - w) * joints.data[static_cast<size_t>(a * row + i)] + w * joints.data[static_cast<size_t>(b * row + i)];
  }
  return out;
}

Bvh make_bvh(const Skeleton& skel, const DoubleArray& joints_in, double fps, const BvhExportOptions& opt,
             PoseTrack* track_out) {
  opt.validate();
  if (!(fps > 0)) throw Error(fmt::format("BVH export: input fps must be > 0, got {}", fps));
  const double out_fps = opt.fps > 0 ? opt.fps : fps;
  DoubleArray joints = resample_positions(joints_in, fps, out_fps);
  const int nj = skel.n_joints;
  const RestPose rest = make_rest_pose(skel, joints, opt.rest);
  PoseTrack track = solve_pose(skel, rest, joints);
  if (opt.in_place)
    for (int64_t t = 0; t < track.root_pos.dim(0); ++t) {
      track.root_pos.data[static_cast<size_t>(t * 3 + 0)] = 0;
      track.root_pos.data[static_cast<size_t>(t * 3 + 2)] = 0;
    }
  if (track_out) *track_out = track;

  const Mat3 axis = opt.axis == UpAxis::kZUp ? axis_rot('X', 90.0) : Mat3::Identity();
  const double s = opt.units_scale;
  // Depth-first order: BVH lists joints as nested blocks; channels follow that order.
  std::vector<std::vector<int>> ch(static_cast<size_t>(nj));
  for (int j = 1; j < nj; ++j) ch[static_cast<size_t>(skel.parents[j])].push_back(j);
  std::vector<int> order, bvh_index(static_cast<size_t>(nj), -1);
  std::function<void(int)> dfs = [&](int j) {
    bvh_index[j] = static_cast<int>(order.size());
    order.push_back(j);
    for (int c : ch[j]) dfs(c);
  };
  dfs(0);
  Bvh bvh;
  bvh.frame_time = 1.0 / out_fps;
  int channel = 0;
  for (int j : order) {
    BvhJoint b;
    b.name = skel.joint_names[j];
    b.parent = skel.parents[j] < 0 ? -1 : bvh_index[skel.parents[j]];
    b.offset = axis * rest.offsets[j] * s;
    if (j == 0) b.channels = {"Xposition", "Yposition", "Zposition"};
    b.channels.insert(b.channels.end(), {"Zrotation", "Xrotation", "Yrotation"});
    if (ch[j].empty()) {
      b.has_end_site = true;
      Vec3 dir = rest.offsets[j].norm() > 1e-9 ? Vec3(rest.offsets[j].normalized()) : Vec3::UnitY();
      b.end_offset = axis * dir * 0.05 * s;
    }
    b.channel_start = channel;
    channel += static_cast<int>(b.channels.size());
    bvh.joints.push_back(b);
  }
  const int64_t nt = track.root_pos.dim(0);
  bvh.frames = DoubleArray({nt, channel});
  std::vector<Vec3> prev(static_cast<size_t>(nj), Vec3::Zero());
  for (int64_t t = 0; t < nt; ++t) {
    double* row = bvh.frames.ptr() + t * channel;
    for (int j : order) {
      const auto& b = bvh.joints[bvh_index[j]];
      int c = b.channel_start;
      if (j == 0) {
        const double* r = track.root_pos.ptr() + t * 3;
        const Vec3 p = axis * Vec3(r[0], r[1], r[2]) * s;
        row[c++] = p.x();
        row[c++] = p.y();
        row[c++] = p.z();
      }
      const double* q = track.local_rot.ptr() + (t * nj + j) * 4;
      const Mat3 local = axis * Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized().toRotationMatrix() *
                         axis.transpose();
      const Vec3 e = euler_zxy(local, prev[j]);  // (x, y, z) degrees
      prev[j] = e;
      row[c++] = e.z();
      row[c++] = e.x();
      row[c++] = e.y();
    }
  }
  return bvh;
}

std::map<std::string, std::string> bvh_joint_map(const Skeleton& skel, const std::string& preset,
                                                 const std::string& map_file) {
  std::map<std::string, std::string> m;
  if (!map_file.empty()) {
    const auto bytes = read_file(map_file);
    std::istringstream in(std::string(bytes.begin(), bytes.end()));
    std::string line;
    int n = 0;
    while (std::getline(in, line)) {
      ++n;
      if (auto h = line.find('#'); h != std::string::npos) line.resize(h);
      auto trim = [](std::string v) {
        while (!v.empty() && std::isspace(static_cast<unsigned char>(v.back()))) v.pop_back();
        size_t b = 0;
        while (b < v.size() && std::isspace(static_cast<unsigned char>(v[b]))) ++b;
        return v.substr(b);
      };
      line = trim(line);
      if (line.empty()) continue;
      const auto eq = line.find('=');
      if (eq == std::string::npos)
        throw Error(fmt::format("'{}': line {}: expected 'our_joint = their_joint', got '{}'", map_file, n, line));
      const std::string ours = trim(line.substr(0, eq)), theirs = trim(line.substr(eq + 1));
      bool known = false;
      for (const auto& jn : skel.joint_names) known |= jn == ours;
      if (!known)
        throw Error(fmt::format("'{}': line {}: '{}' is not a joint of skeleton '{}' (joints: {})", map_file, n,
                                ours, skel.name, fmt::join(skel.joint_names, ", ")));
      m[ours] = theirs;
    }
    return m;
  }
  static const std::map<std::string, std::map<std::string, std::string>> kPresets = {
      {"mixamo",
       {{"pelvis", "Hips"}, {"left_hip", "LeftUpLeg"}, {"right_hip", "RightUpLeg"}, {"spine1", "Spine"},
        {"left_knee", "LeftLeg"}, {"right_knee", "RightLeg"}, {"spine2", "Spine1"},
        {"left_ankle", "LeftFoot"}, {"right_ankle", "RightFoot"}, {"spine3", "Spine2"},
        {"left_foot", "LeftToeBase"}, {"right_foot", "RightToeBase"}, {"neck", "Neck"},
        {"left_collar", "LeftShoulder"}, {"right_collar", "RightShoulder"}, {"head", "Head"},
        {"left_shoulder", "LeftArm"}, {"right_shoulder", "RightArm"}, {"left_elbow", "LeftForeArm"},
        {"right_elbow", "RightForeArm"}, {"left_wrist", "LeftHand"}, {"right_wrist", "RightHand"}}},
      {"cmu",
       {{"pelvis", "Hips"}, {"left_hip", "LeftUpLeg"}, {"right_hip", "RightUpLeg"}, {"spine1", "LowerBack"},
        {"left_knee", "LeftLeg"}, {"right_knee", "RightLeg"}, {"spine2", "Spine"},
        {"left_ankle", "LeftFoot"}, {"right_ankle", "RightFoot"}, {"spine3", "Spine1"},
        {"left_foot", "LeftToeBase"}, {"right_foot", "RightToeBase"}, {"neck", "Neck"},
        {"left_collar", "LeftShoulder"}, {"right_collar", "RightShoulder"}, {"head", "Head"},
        {"left_shoulder", "LeftArm"}, {"right_shoulder", "RightArm"}, {"left_elbow", "LeftForeArm"},
        {"right_elbow", "RightForeArm"}, {"left_wrist", "LeftHand"}, {"right_wrist", "RightHand"}}},
  };
  if (preset == "ours") {
    for (const auto& jn : skel.joint_names) m[jn] = jn;
    return m;
  }
  const auto it = kPresets.find(preset);
  if (it == kPresets.end() || skel.name != "t2m")
    throw Error(fmt::format("unknown joint-map preset '{}' for skeleton '{}' (presets: ours, mixamo, cmu; or "
                            "give a map file)", preset, skel.name));
  return it->second;
}

namespace {

struct Units {
  const char* name;
  double scale;  // file units -> metres
};
constexpr Units kUnits[] = {
    {"m", 1.0}, {"cm", 0.01}, {"mm", 0.001}, {"in", 0.0254}, {"cmu", 0.0254 / 0.45}};

Vec3 joint_at(const DoubleArray& a, int64_t t, int j) {
  const double* p = a.ptr() + (t * a.dim(1) + j) * 3;
  return Vec3(p[0], p[1], p[2]);
}

}  // namespace

DoubleArray import_bvh(const Bvh& bvh, const Skeleton& skel, const BvhImportOptions& opt,
                       BvhImportReport* report) {
  const std::string what = bvh.source.empty() ? std::string("BVH import") : bvh.source;
  if (bvh.n_frames() < 1) throw Error(fmt::format("{}: the file has no frames", what));
  BvhRig rig;
  if (!opt.map_file.empty()) {
    rig = bvh_rig_with_map(bvh, skel, bvh_joint_map(skel, "", opt.map_file),
                           fmt::format("'{}'", opt.map_file));
  } else if (opt.preset == "auto") {
    rig = find_bvh_rig(bvh, skel);
  } else {
    rig = bvh_rig_from_map(bvh, skel, bvh_joint_map(skel, opt.preset), opt.preset);
  }
  std::vector<std::string> notes = rig.notes;
  DoubleArray pos = bvh_rig_positions(bvh, rig);  // [T, J, 3] file units
  const int64_t nt = pos.dim(0);
  const int nj = skel.n_joints;
  const int head = skel.n_joints > 15 ? 15 : skel.n_joints - 1;

  // Up: the body's pelvis -> head direction averaged over the clip (robust to sitting, where the
  // feet are ahead of the body), snapped to an axis. The rest pose may be authored otherwise.
  Vec3 mean_up = Vec3::Zero();
  for (int64_t t = 0; t < nt; ++t) mean_up += joint_at(pos, t, head) - joint_at(pos, t, 0);
  Vec3 up = Vec3::Zero();
  if (opt.axis == "auto") {
    int k = 0;
    mean_up.cwiseAbs().maxCoeff(&k);
    up[k] = mean_up[k] < 0 ? -1 : 1;
    notes.push_back(fmt::format(
        "up axis {}{} from the pelvis -> head direction in the data{}", up[k] < 0 ? "-" : "+",
        "XYZ"[k], up.dot(rig.rest_up) < 0.5 ? " (the rest pose is authored otherwise)" : ""));
  } else if (opt.axis == "y-up") {
    up = Vec3::UnitY();
  } else if (opt.axis == "z-up") {
    up = Vec3::UnitZ();
  } else {
    throw Error(fmt::format("{}: unknown axis '{}' (expected auto, y-up or z-up)", what, opt.axis));
  }
  if (mean_up.dot(up) <= 0)
    throw Error(fmt::format("{}: the body is upside down along {} (head below the pelvis)", what,
                            opt.axis == "auto" ? "its up axis" : opt.axis));
  int up_k = 0;
  up.cwiseAbs().maxCoeff(&up_k);
  const std::string axis = std::string(up[up_k] < 0 ? "-" : "") + "xyz"[up_k] + "-up";
  // The rotation that takes `up` to +Y: Z up is -90 degrees about X, (x, y, z) -> (x, z, -y),
  // the inverse of motion-export --axis z-up.
  Mat3 to_y = Mat3::Identity();
  if (axis == "z-up")
    to_y = axis_rot('X', -90.0);
  else if (axis == "-z-up")
    to_y = axis_rot('X', 90.0);
  else if (axis == "x-up")
    to_y = axis_rot('Z', 90.0);
  else if (axis == "-x-up")
    to_y = axis_rot('Z', -90.0);
  else if (axis == "-y-up")
    to_y = axis_rot('X', 180.0);

  // Units: the candidate that makes the rest pose's head height about 1.5 m (our head joint on
  // an adult) and the root's median height above the lowest joint in the data about 0.9 m.
  const DoubleArray rest = bvh_rig_rest_positions(bvh, rig);
  double rest_low = 1e300;
  for (int j = 0; j < nj; ++j)
    rest_low = std::min(rest_low, joint_at(rest, 0, j).dot(rig.rest_up) / 1.0);
  const double rest_height = joint_at(rest, 0, head).dot(rig.rest_up) - rest_low;
  std::vector<double> root_h(static_cast<size_t>(nt));
  for (int64_t t = 0; t < nt; ++t) {
    double low = 1e300;
    for (int j = 0; j < nj; ++j) low = std::min(low, joint_at(pos, t, j).dot(up));
    root_h[static_cast<size_t>(t)] = joint_at(pos, t, 0).dot(up) - low;
  }
  std::nth_element(root_h.begin(), root_h.begin() + nt / 2, root_h.end());
  const double data_height = root_h[static_cast<size_t>(nt / 2)];
  double scale = 0;
  std::string units = opt.units;
  if (opt.units == "auto") {
    if (!(rest_height > 0) || !(data_height > 0))
      throw Error(fmt::format(
          "{}: cannot tell the units: the head is {} file units above the feet in the rest pose "
          "and the root {} above the lowest joint in the data; give --units m|cm|mm|in|cmu",
          what, rest_height, data_height));
    double best = 1e300;
    for (const auto& u : kUnits) {
      const double score = std::abs(std::log(u.scale * rest_height / 1.5)) +
                           0.5 * std::abs(std::log(u.scale * data_height / 0.9));
      if (score < best) best = score, scale = u.scale, units = u.name;
    }
    if (best > 1.0)
      throw Error(fmt::format(
          "{}: cannot tell the units: a head height of {:.4g} file units in the rest pose and a "
          "root height of {:.4g} in the data fit no human in m, cm, mm, in or cmu; give --units",
          what, rest_height, data_height));
    notes.push_back(fmt::format(
        "units {} (x{:.6g} m): the rest pose's head is {:.4g} units ({:.2f} m) above the feet, "
        "the root {:.4g} units ({:.2f} m) above the lowest joint in the data (median)",
        units, scale, rest_height, rest_height * scale, data_height, data_height * scale));
  } else {
    for (const auto& u : kUnits)
      if (opt.units == u.name) scale = u.scale;
    if (scale == 0)
      throw Error(fmt::format("{}: unknown units '{}' (expected auto, m, cm, mm, in, cmu)", what,
                              opt.units));
  }
  // Synthesized joints with a length in metres (toes) get it now that the units are known.
  bool rescaled = false;
  for (auto& src : rig.joints)
    if (src.length_m > 0 && src.a.offset.norm() > 0) {
      src.a.offset *= src.length_m / scale / src.a.offset.norm();
      rescaled = true;
    }
  if (rescaled) pos = bvh_rig_positions(bvh, rig);
  for (int64_t i = 0; i < nt * nj; ++i) {
    double* p = pos.ptr() + i * 3;
    const Vec3 v = to_y * Vec3(p[0], p[1], p[2]) * scale;
    p[0] = v.x();
    p[1] = v.y();
    p[2] = v.z();
  }
  const double src_fps = 1.0 / bvh.frame_time;
  if (report) {
    report->preset = rig.method;
    report->scale = scale;
    report->units = units;
    report->axis = axis;
    report->source_fps = src_fps;
    report->mapped.clear();
    for (int j = 0; j < nj; ++j)
      report->mapped.push_back(fmt::format("{} <- {}", skel.joint_names[static_cast<size_t>(j)],
                                           rig.joints[static_cast<size_t>(j)].how));
    report->notes = notes;
  }
  return resample_positions(pos, src_fps, opt.fps);
}

}  // namespace motion

// SMPL-H joints and HumanML3D's raw pose processing (motion/amass.h).
#include "motion/data/amass.h"

#include <Eigen/Geometry>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>

#include "motion/core/error.h"
#include "motion/io/npy.h"
#include "motion/io/zip.h"

namespace motion {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;

NpyArray npz_entry(const ZipReader& zip, const std::string& key) {
  const ZipEntry* e = zip.find(key + ".npy");
  if (!e) throw Error(zip.what() + ": no array '" + key + "'");
  const std::vector<uint8_t> bytes = zip.read(*e);
  return parse_npy(bytes.data(), bytes.size(), zip.what() + " '" + key + "'");
}

bool npz_has(const ZipReader& zip, const std::string& key) { return zip.find(key + ".npy") != nullptr; }

// A 0-d or 1-element string array ('<U' UTF-32 or '|S' bytes), which parse_npy does not take.
std::string npz_string(const ZipReader& zip, const std::string& key) {
  const std::vector<uint8_t> b = zip.read(key + ".npy");
  const std::string what = zip.what() + " '" + key + "'";
  if (b.size() < 10 || std::memcmp(b.data(), "\x93NUMPY", 6) != 0) throw Error(what + ": not a .npy image");
  const int major = b[6];
  const size_t hlen = major == 1 ? (b[8] | (b[9] << 8)) : (b[8] | (b[9] << 8) | (b[10] << 16) | (size_t(b[11]) << 24));
  const size_t off = major == 1 ? 10 : 12;
  if (off + hlen > b.size()) throw Error(what + ": truncated header");
  const std::string header(reinterpret_cast<const char*>(b.data() + off), hlen);
  const size_t d = header.find("'descr'");
  const size_t q1 = header.find('\'', header.find(':', d) + 1), q2 = header.find('\'', q1 + 1);
  if (d == std::string::npos || q1 == std::string::npos || q2 == std::string::npos)
    throw Error(what + ": no descr in the header");
  const std::string descr = header.substr(q1 + 1, q2 - q1 - 1);
  const uint8_t* data = b.data() + off + hlen;
  const size_t n = b.size() - off - hlen;
  std::string out;
  if (descr.size() > 2 && descr[1] == 'U') {
    for (size_t i = 0; i + 4 <= n; i += 4) {
      const uint32_t c = data[i] | (data[i + 1] << 8) | (data[i + 2] << 16) | (uint32_t(data[i + 3]) << 24);
      if (c == 0) break;
      out.push_back(c < 128 ? static_cast<char>(c) : '?');
    }
  } else if (descr.size() > 2 && descr[1] == 'S') {
    for (size_t i = 0; i < n && data[i]; ++i) out.push_back(static_cast<char>(data[i]));
  } else {
    throw Error(what + ": expected a string array, got dtype '" + descr + "'");
  }
  return out;
}

Matrix3d rodrigues(const double* r) {
  const Vector3d v(r[0], r[1], r[2]);
  const double angle = v.norm();
  if (angle < 1e-12) return Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, v / angle).toRotationMatrix();
}

// Python's a[start:end] bounds on a length n.
void py_slice(int64_t n, int64_t start, int64_t end, int64_t* b, int64_t* e) {
  if (start < 0) start += n;
  if (end < 0) end += n;
  *b = std::min(n, std::max<int64_t>(0, start));
  *e = std::min(n, std::max<int64_t>(0, end));
}

}  // namespace

BodyModel BodyModel::load_npz(const std::string& path, int n_betas) {
  try {
    const ZipReader zip = ZipReader::open(path);
    const DoubleArray jreg = npz_entry(zip, "J_regressor").to<double>();
    const DoubleArray vt = npz_entry(zip, "v_template").to<double>();
    const DoubleArray sd = npz_entry(zip, "shapedirs").to<double>();
    const IntArray kt = npz_entry(zip, "kintree_table").to<int64_t>();
    if (jreg.ndim() != 2) throw Error("J_regressor: expected [J, V], got " + shape_str(jreg.shape));
    const int64_t J = jreg.dim(0), V = jreg.dim(1);
    if (vt.shape != Shape{V, 3}) throw Error("v_template: expected (" + std::to_string(V) + ", 3), got " + shape_str(vt.shape));
    if (sd.ndim() != 3 || sd.dim(0) != V || sd.dim(1) != 3)
      throw Error("shapedirs: expected (" + std::to_string(V) + ", 3, B), got " + shape_str(sd.shape));
    if (kt.ndim() != 2 || kt.dim(0) != 2 || kt.dim(1) != J)
      throw Error("kintree_table: expected (2, " + std::to_string(J) + "), got " + shape_str(kt.shape));
    const int64_t B = std::min<int64_t>(n_betas, sd.dim(2)), Bs = sd.dim(2);
    BodyModel m;
    m.joint_template = DoubleArray({J, 3});
    m.joint_shapedirs = DoubleArray({J, 3, B});
    for (int64_t j = 0; j < J; ++j)
      for (int64_t v = 0; v < V; ++v) {
        const double w = jreg.data[j * V + v];
        if (w == 0.0) continue;
        for (int c = 0; c < 3; ++c) {
          m.joint_template.data[j * 3 + c] += w * vt.data[v * 3 + c];
          for (int64_t k = 0; k < B; ++k)
            m.joint_shapedirs.data[(j * 3 + c) * B + k] += w * sd.data[(v * 3 + c) * Bs + k];
        }
      }
    m.parents.resize(J);
    for (int64_t j = 0; j < J; ++j) {
      const int64_t p = kt.data[j];
      m.parents[j] = (j == 0 || p < 0 || p >= J) ? -1 : static_cast<int>(p);
      if (j > 0 && (m.parents[j] < 0 || m.parents[j] >= j))
        throw Error("kintree_table: joint " + std::to_string(j) + " has parent " + std::to_string(p) +
                    ", expected an earlier joint");
    }
    return m;
  } catch (const std::exception& e) {
    rethrow_with_context("body model '" + path + "'", e);
  }
}

DoubleArray BodyModel::rest_joints(const std::vector<double>& betas) const {
  const int64_t J = n_joints(), B = n_betas();
  DoubleArray out = joint_template;
  for (int64_t j = 0; j < J; ++j)
    for (int c = 0; c < 3; ++c)
      for (int64_t k = 0; k < B && k < static_cast<int64_t>(betas.size()); ++k)
        out.data[j * 3 + c] += joint_shapedirs.data[(j * 3 + c) * B + k] * betas[k];
  return out;
}

DoubleArray BodyModel::posed_joints(const DoubleArray& poses, const DoubleArray& trans,
                                    const std::vector<double>& betas) const {
  const int J = n_joints();
  if (poses.ndim() != 2 || poses.dim(1) % 3 != 0 || poses.dim(1) / 3 > J)
    throw Error("posed_joints: expected poses [T, 3K] with K <= " + std::to_string(J) + ", got " + shape_str(poses.shape));
  const int64_t T = poses.dim(0), K = poses.dim(1) / 3;
  if (trans.shape != Shape{T, 3})
    throw Error("posed_joints: expected trans (" + std::to_string(T) + ", 3), got " + shape_str(trans.shape));
  const DoubleArray rest = rest_joints(betas);
  std::vector<Vector3d> r(J);
  for (int j = 0; j < J; ++j) r[j] = Vector3d(rest.data[j * 3], rest.data[j * 3 + 1], rest.data[j * 3 + 2]);
  DoubleArray out({T, J, 3});
  std::vector<Matrix3d> g(J);
  std::vector<Vector3d> p(J);
  for (int64_t t = 0; t < T; ++t) {
    for (int j = 0; j < J; ++j) {
      const Matrix3d R = j < K ? rodrigues(poses.ptr() + t * 3 * K + 3 * j) : Matrix3d::Identity();
      const int par = parents[j];
      if (par < 0) {
        g[j] = R;
        p[j] = r[j];
      } else {
        g[j] = g[par] * R;
        p[j] = p[par] + g[par] * (r[j] - r[par]);
      }
      const Vector3d q = p[j] + Vector3d(trans.data[t * 3], trans.data[t * 3 + 1], trans.data[t * 3 + 2]);
      for (int c = 0; c < 3; ++c) out.data[(t * J + j) * 3 + c] = q[c];
    }
  }
  return out;
}

AmassSequence AmassSequence::load_npz(const std::string& path, bool* has_motion) {
  try {
    const ZipReader zip = ZipReader::open(path);
    AmassSequence s;
    const bool motion = npz_has(zip, "mocap_framerate") && npz_has(zip, "trans") && npz_has(zip, "poses");
    if (has_motion) *has_motion = motion;
    if (!motion) {
      if (has_motion) return s;
      throw Error("no mocap_framerate/trans/poses (not a motion file)");
    }
    s.poses = npz_entry(zip, "poses").to<double>();
    s.trans = npz_entry(zip, "trans").to<double>();
    const DoubleArray fps = npz_entry(zip, "mocap_framerate").to<double>();
    if (fps.numel() != 1) throw Error("mocap_framerate: expected a scalar, got " + shape_str(fps.shape));
    s.fps = fps.data[0];
    if (npz_has(zip, "betas")) s.betas = npz_entry(zip, "betas").to<double>().data;
    if (npz_has(zip, "gender")) s.gender = npz_string(zip, "gender");
    if (s.poses.ndim() != 2 || s.trans.ndim() != 2 || s.trans.dim(1) != 3 || s.poses.dim(0) != s.trans.dim(0))
      throw Error("expected poses [T, 3K] and trans [T, 3], got " + shape_str(s.poses.shape) + " and " +
                  shape_str(s.trans.shape));
    return s;
  } catch (const std::exception& e) {
    rethrow_with_context("AMASS sequence '" + path + "'", e);
  }
}

int downsample_stride(double fps, double target_fps) {
  const int s = static_cast<int>(fps / target_fps);
  if (s < 1) throw Error("frame rate " + std::to_string(fps) + " fps is below " + std::to_string(target_fps) + " fps");
  return s;
}

DoubleArray amass_to_pose(const AmassSequence& seq, const BodyModel& male, const BodyModel& female) {
  const BodyModel& bm = seq.gender == "male" ? male : female;
  const int stride = downsample_stride(seq.fps);
  const int64_t T = seq.trans.dim(0), n = (T + stride - 1) / stride, D = seq.poses.dim(1);
  DoubleArray poses({n, D}), trans({n, 3});
  for (int64_t i = 0; i < n; ++i) {
    std::memcpy(poses.ptr() + i * D, seq.poses.ptr() + i * stride * D, sizeof(double) * D);
    std::memcpy(trans.ptr() + i * 3, seq.trans.ptr() + i * stride * 3, sizeof(double) * 3);
  }
  std::vector<double> betas(seq.betas.begin(), seq.betas.begin() + std::min<size_t>(10, seq.betas.size()));
  DoubleArray j = bm.posed_joints(poses, trans, betas);
  for (int64_t k = 0; k < j.numel() / 3; ++k) std::swap(j.data[k * 3 + 1], j.data[k * 3 + 2]);
  return j;
}

std::vector<IndexRow> read_index_csv(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw Error("'" + path + "': cannot open");
  std::vector<IndexRow> rows;
  std::string line;
  int64_t ln = 0;
  while (std::getline(in, line)) {
    ++ln;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    if (ln == 1 && line.rfind("source_path", 0) == 0) continue;
    std::vector<std::string> f;
    std::stringstream ss(line);
    for (std::string x; std::getline(ss, x, ',');) f.push_back(x);
    if (f.size() != 4)
      throw Error("'" + path + "' line " + std::to_string(ln) + ": expected 4 fields source_path,start_frame,end_frame,new_name, got " + std::to_string(f.size()));
    IndexRow r;
    r.source_path = f[0];
    try {
      size_t used = 0;
      r.start_frame = std::stoll(f[1], &used);
      if (used != f[1].size()) throw std::invalid_argument("x");
      r.end_frame = std::stoll(f[2], &used);
      if (used != f[2].size()) throw std::invalid_argument("x");
    } catch (const std::exception&) {
      throw Error("'" + path + "' line " + std::to_string(ln) + ": bad frame numbers '" + f[1] + "', '" + f[2] + "'");
    }
    r.new_name = f[3];
    rows.push_back(r);
  }
  return rows;
}

bool is_humanact12(const std::string& p) { return p.find("humanact12") != std::string::npos; }

int64_t leading_trim_frames(const std::string& p) {
  if (is_humanact12(p)) return 0;
  // Several may match in theory; the reference applies each in turn, so they add up.
  int64_t t = 0;
  if (p.find("Eyes_Japan_Dataset") != std::string::npos) t += 3 * 20;
  if (p.find("MPI_HDM05") != std::string::npos) t += 3 * 20;
  if (p.find("TotalCapture") != std::string::npos) t += 1 * 20;
  if (p.find("MPI_Limits") != std::string::npos) t += 1 * 20;
  if (p.find("Transitions_mocap") != std::string::npos) t += 10;
  return t;
}

DoubleArray segment_clip(const DoubleArray& data, const IndexRow& row) {
  if (data.ndim() != 3 || data.dim(2) != 3)
    throw Error("segment '" + row.new_name + "': expected pose data [T, J, 3], got " + shape_str(data.shape));
  const int64_t T = data.dim(0), J = data.dim(1);
  int64_t b = 0, e = T;
  const bool h12 = is_humanact12(row.source_path);
  if (!h12) {
    const int64_t trim = std::min(T, leading_trim_frames(row.source_path));
    int64_t sb, se;
    py_slice(T - trim, row.start_frame, row.end_frame, &sb, &se);
    b = trim + sb;
    e = trim + std::max(sb, se);
  }
  if (e <= b)
    throw Error("segment '" + row.new_name + "' of '" + row.source_path + "': frames [" +
                std::to_string(row.start_frame) + ", " + std::to_string(row.end_frame) + ") of " +
                std::to_string(T) + " are empty");
  DoubleArray out({e - b, J, 3});
  std::memcpy(out.ptr(), data.ptr() + b * J * 3, sizeof(double) * (e - b) * J * 3);
  if (!h12)
    for (int64_t k = 0; k < out.numel() / 3; ++k) out.data[k * 3] = -out.data[k * 3];
  return out;
}

DoubleArray mirror_raw_joints(const DoubleArray& joints) {
  if (joints.ndim() != 3 || joints.dim(2) != 3 || joints.dim(1) < 22)
    throw Error("mirror_raw_joints: expected joints [T, J >= 22, 3], got " + shape_str(joints.shape));
  static const int kRight[] = {2, 5, 8, 11, 14, 17, 19, 21};
  static const int kLeft[] = {1, 4, 7, 10, 13, 16, 18, 20};
  static const int kLeftHand[] = {22, 23, 24, 34, 35, 36, 25, 26, 27, 31, 32, 33, 28, 29, 30};
  static const int kRightHand[] = {43, 44, 45, 46, 47, 48, 40, 41, 42, 37, 38, 39, 49, 50, 51};
  const int64_t T = joints.dim(0), J = joints.dim(1);
  if (J > 24 && J < 52)
    throw Error("mirror_raw_joints: expected 22, 24 or 52 joints, got " + std::to_string(J));
  DoubleArray out = joints;
  auto swap_joint = [&](int64_t t, int a, int b) {
    for (int c = 0; c < 3; ++c) std::swap(out.data[(t * J + a) * 3 + c], out.data[(t * J + b) * 3 + c]);
  };
  for (int64_t t = 0; t < T; ++t) {
    for (int64_t j = 0; j < J; ++j) out.data[(t * J + j) * 3] = -out.data[(t * J + j) * 3];
    for (int k = 0; k < 8; ++k) swap_joint(t, kRight[k], kLeft[k]);
    if (J > 24)
      for (int k = 0; k < 15; ++k) swap_joint(t, kRightHand[k], kLeftHand[k]);
  }
  return out;
}

}  // namespace motion

#include "motion/interchange/gltf.h"

#include <fmt/format.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstring>
#include <nlohmann/json.hpp>
#include <set>

#include "motion/interchange/bvh.h"
#include "motion/core/error.h"
#include "motion/io/file.h"

namespace motion {
namespace {

using Vec3 = Eigen::Vector3d;
using json = nlohmann::json;

constexpr uint32_t kMagic = 0x46546C67;    // "glTF"
constexpr uint32_t kChunkJson = 0x4E4F534A;  // "JSON"
constexpr uint32_t kChunkBin = 0x004E4942;   // "BIN\0"
constexpr int kFloat = 5126, kUShort = 5123, kUInt = 5125, kUByte = 5121, kShort = 5122, kByte = 5120;

class BinBuilder {
 public:
  // Appends data as a new buffer view (4-byte aligned); returns its index.
  int add_view(const void* data, size_t size, int target, json& views) {
    while (bin_.size() % 4) bin_.push_back(0);
    json v = {{"buffer", 0}, {"byteOffset", bin_.size()}, {"byteLength", size}};
    if (target) v["target"] = target;
    views.push_back(v);
    const auto* p = static_cast<const uint8_t*>(data);
    bin_.insert(bin_.end(), p, p + size);
    return static_cast<int>(views.size()) - 1;
  }
  std::vector<uint8_t>& bytes() { return bin_; }

 private:
  std::vector<uint8_t> bin_;
};

int add_accessor(json& accessors, int view, int component, int64_t count, const char* type,
                 const std::vector<float>* min = nullptr, const std::vector<float>* max = nullptr) {
  json a = {{"bufferView", view}, {"componentType", component}, {"count", count}, {"type", type}};
  if (min) a["min"] = *min;
  if (max) a["max"] = *max;
  accessors.push_back(a);
  return static_cast<int>(accessors.size()) - 1;
}

int type_components(const std::string& t) {
  if (t == "SCALAR") return 1;
  if (t == "VEC2") return 2;
  if (t == "VEC3") return 3;
  if (t == "VEC4") return 4;
  if (t == "MAT2") return 4;
  if (t == "MAT3") return 9;
  if (t == "MAT4") return 16;
  return 0;
}

int component_size(int c) {
  switch (c) {
    case kByte: case kUByte: return 1;
    case kShort: case kUShort: return 2;
    case kUInt: case kFloat: return 4;
    default: return 0;
  }
}

}  // namespace

std::vector<uint8_t> make_glb(const Skeleton& skel, const DoubleArray& joints, double fps, const GlbOptions& opt) {
  if (!(fps > 0)) throw Error(fmt::format("GLB export: fps must be > 0, got {}", fps));
  const int nj = skel.n_joints;
  const RestPose rest = make_rest_pose(skel, joints, opt.rest);
  PoseTrack track = solve_pose(skel, rest, joints);
  const int64_t nt = track.root_pos.dim(0);
  if (opt.in_place)
    for (int64_t t = 0; t < nt; ++t) {
      track.root_pos.data[static_cast<size_t>(t * 3)] = 0;
      track.root_pos.data[static_cast<size_t>(t * 3 + 2)] = 0;
    }
  json gl;
  gl["asset"] = {{"version", "2.0"}, {"generator", "bipo-motion motion-export"}};
  json nodes = json::array(), accessors = json::array(), views = json::array();
  BinBuilder bin;

  // Joint nodes in skeleton order; the bind pose is the rest pose at the first frame's root.
  const Vec3 root0(track.root_pos.data[0], track.root_pos.data[1], track.root_pos.data[2]);
  std::vector<Vec3> bind(static_cast<size_t>(nj));
  for (int j = 0; j < nj; ++j) {
    json n = {{"name", skel.joint_names[j]}};
    const Vec3 t = j == 0 ? root0 : rest.offsets[j];
    n["translation"] = {t.x(), t.y(), t.z()};
    std::vector<int> kids;
    for (int c = 1; c < nj; ++c)
      if (skel.parents[c] == j) kids.push_back(c);
    if (!kids.empty()) n["children"] = kids;
    nodes.push_back(n);
    bind[j] = j == 0 ? root0 : Vec3(bind[skel.parents[j]] + rest.offsets[j]);
  }

  // Skin: inverse bind matrices are pure translations (rest rotations are identity).
  std::vector<float> ibm;
  for (int j = 0; j < nj; ++j) {
    float m[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
    m[12] = static_cast<float>(-bind[j].x());
    m[13] = static_cast<float>(-bind[j].y());
    m[14] = static_cast<float>(-bind[j].z());
    ibm.insert(ibm.end(), m, m + 16);
  }
  const int ibm_acc = add_accessor(accessors, bin.add_view(ibm.data(), ibm.size() * 4, 0, views), kFloat, nj, "MAT4");
  std::vector<int> joint_nodes(static_cast<size_t>(nj));
  for (int j = 0; j < nj; ++j) joint_nodes[j] = j;
  gl["skins"] = json::array({{{"joints", joint_nodes}, {"inverseBindMatrices", ibm_acc}, {"skeleton", 0}}});

  std::vector<int> scene_nodes = {0};
  if (opt.with_mesh) {
    // One box per bone in the bind pose, every vertex bound to the bone's parent joint.
    std::vector<float> pos;
    std::vector<uint16_t> jnt, idx;
    std::vector<float> wgt;
    const double w = opt.bone_width / 2;
    for (int j = 1; j < nj; ++j) {
      const int p = skel.parents[j];
      const Vec3 a = bind[p], b = bind[j];
      Vec3 axis = b - a;
      if (axis.norm() < 1e-6) continue;
      axis.normalize();
      const Vec3 ref = std::abs(axis.y()) < 0.9 ? Vec3::UnitY() : Vec3::UnitX();
      const Vec3 u = axis.cross(ref).normalized() * w, v = axis.cross(u).normalized() * w;
      const auto base = static_cast<uint16_t>(pos.size() / 3);
      for (int e = 0; e < 2; ++e)
        for (int k = 0; k < 4; ++k) {
          const Vec3 c = (e ? b : a) + ((k & 1) ? u : Vec3(-u)) + ((k & 2) ? v : Vec3(-v));
          pos.insert(pos.end(), {static_cast<float>(c.x()), static_cast<float>(c.y()), static_cast<float>(c.z())});
          jnt.insert(jnt.end(), {static_cast<uint16_t>(p), 0, 0, 0});
          wgt.insert(wgt.end(), {1.f, 0.f, 0.f, 0.f});
        }
      // 12 triangles, outward winding.
      static const int kFaces[12][3] = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                                        {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
      for (const auto& f : kFaces)
        for (int k : f) idx.push_back(static_cast<uint16_t>(base + k));
    }
    const int64_t nv = static_cast<int64_t>(pos.size() / 3);
    std::vector<float> mn(3, 1e30f), mx(3, -1e30f);
    for (int64_t i = 0; i < nv; ++i)
      for (int k = 0; k < 3; ++k) {
        mn[k] = std::min(mn[k], pos[static_cast<size_t>(i * 3 + k)]);
        mx[k] = std::max(mx[k], pos[static_cast<size_t>(i * 3 + k)]);
      }
    const int a_pos = add_accessor(accessors, bin.add_view(pos.data(), pos.size() * 4, 34962, views), kFloat, nv, "VEC3", &mn, &mx);
    const int a_jnt = add_accessor(accessors, bin.add_view(jnt.data(), jnt.size() * 2, 34962, views), kUShort, nv, "VEC4");
    const int a_wgt = add_accessor(accessors, bin.add_view(wgt.data(), wgt.size() * 4, 34962, views), kFloat, nv, "VEC4");
    const int a_idx = add_accessor(accessors, bin.add_view(idx.data(), idx.size() * 2, 34963, views), kUShort,
                                   static_cast<int64_t>(idx.size()), "SCALAR");
    gl["materials"] = json::array({{{"name", "bones"},
                                    {"pbrMetallicRoughness", {{"baseColorFactor", {0.8, 0.55, 0.3, 1.0}},
                                                              {"metallicFactor", 0.0}, {"roughnessFactor", 0.8}}}}});
    gl["meshes"] = json::array({{{"name", opt.name + "_bones"},
                                 {"primitives", json::array({{{"attributes", {{"POSITION", a_pos}, {"JOINTS_0", a_jnt},
                                                                              {"WEIGHTS_0", a_wgt}}},
                                                              {"indices", a_idx}, {"material", 0}}})}}});
    nodes.push_back({{"name", opt.name + "_mesh"}, {"mesh", 0}, {"skin", 0}});
    scene_nodes.push_back(nj);
  }

  // Animation: one rotation channel per joint and the root translation, linear.
  std::vector<float> times(static_cast<size_t>(nt));
  for (int64_t t = 0; t < nt; ++t) times[static_cast<size_t>(t)] = static_cast<float>(static_cast<double>(t) / fps);
  std::vector<float> tmin = {times.front()}, tmax = {times.back()};
  const int a_time = add_accessor(accessors, bin.add_view(times.data(), times.size() * 4, 0, views), kFloat, nt, "SCALAR", &tmin, &tmax);
  json samplers = json::array(), channels = json::array();
  std::vector<float> buf;
  for (int j = 0; j < nj; ++j) {
    buf.clear();
    for (int64_t t = 0; t < nt; ++t) {
      const double* q = track.local_rot.ptr() + (t * nj + j) * 4;  // w, x, y, z
      buf.insert(buf.end(), {static_cast<float>(q[1]), static_cast<float>(q[2]), static_cast<float>(q[3]),
                             static_cast<float>(q[0])});
    }
    const int a = add_accessor(accessors, bin.add_view(buf.data(), buf.size() * 4, 0, views), kFloat, nt, "VEC4");
    samplers.push_back({{"input", a_time}, {"output", a}, {"interpolation", "LINEAR"}});
    channels.push_back({{"sampler", samplers.size() - 1}, {"target", {{"node", j}, {"path", "rotation"}}}});
  }
  buf.clear();
  for (int64_t t = 0; t < nt; ++t)
    for (int k = 0; k < 3; ++k) buf.push_back(static_cast<float>(track.root_pos.data[static_cast<size_t>(t * 3 + k)]));
  const int a_tr = add_accessor(accessors, bin.add_view(buf.data(), buf.size() * 4, 0, views), kFloat, nt, "VEC3");
  samplers.push_back({{"input", a_time}, {"output", a_tr}, {"interpolation", "LINEAR"}});
  channels.push_back({{"sampler", samplers.size() - 1}, {"target", {{"node", 0}, {"path", "translation"}}}});
  gl["animations"] = json::array({{{"name", opt.name}, {"samplers", samplers}, {"channels", channels}}});

  gl["nodes"] = nodes;
  gl["scenes"] = json::array({{{"name", opt.name}, {"nodes", scene_nodes}}});
  gl["scene"] = 0;
  gl["accessors"] = accessors;
  gl["bufferViews"] = views;
  auto& bytes = bin.bytes();
  gl["buffers"] = json::array({{{"byteLength", bytes.size()}}});
  while (bytes.size() % 4) bytes.push_back(0);

  std::string js = gl.dump();
  while (js.size() % 4) js.push_back(' ');
  const uint32_t total = static_cast<uint32_t>(12 + 8 + js.size() + 8 + bytes.size());
  std::vector<uint8_t> out;
  out.reserve(total);
  auto u32 = [&](uint32_t v) {
    for (int k = 0; k < 4; ++k) out.push_back(static_cast<uint8_t>(v >> (8 * k)));
  };
  u32(kMagic);
  u32(2);
  u32(total);
  u32(static_cast<uint32_t>(js.size()));
  u32(kChunkJson);
  out.insert(out.end(), js.begin(), js.end());
  u32(static_cast<uint32_t>(bytes.size()));
  u32(kChunkBin);
  out.insert(out.end(), bytes.begin(), bytes.end());
  return out;
}

void write_glb(const std::string& path, const std::vector<uint8_t>& glb) {
  write_file_atomic(path, glb.data(), glb.size());
}

std::vector<std::string> validate_glb(const uint8_t* data, size_t size, GlbSummary* summary) {
  std::vector<std::string> bad;
  auto u32 = [&](size_t off) {
    uint32_t v;
    std::memcpy(&v, data + off, 4);
    return v;
  };
  if (size < 20) return {fmt::format("file of {} bytes is shorter than a GLB header and chunk header", size)};
  if (u32(0) != kMagic) bad.push_back("bad magic (expected 'glTF')");
  if (u32(4) != 2) bad.push_back(fmt::format("container version {} (expected 2)", u32(4)));
  if (u32(8) != size) bad.push_back(fmt::format("header length {} != file size {}", u32(8), size));
  const uint32_t jlen = u32(12);
  if (u32(16) != kChunkJson) bad.push_back("first chunk is not JSON");
  if (jlen % 4) bad.push_back("JSON chunk length is not a multiple of 4");
  if (20 + static_cast<size_t>(jlen) > size) return bad.push_back("JSON chunk runs past the end"), bad;
  const std::string js(reinterpret_cast<const char*>(data + 20), jlen);
  const uint8_t* bin = nullptr;
  size_t bin_len = 0;
  const size_t boff = 20 + jlen;
  if (boff < size) {
    if (boff + 8 > size) return bad.push_back("truncated BIN chunk header"), bad;
    bin_len = u32(boff);
    if (u32(boff + 4) != kChunkBin) bad.push_back("second chunk is not BIN");
    if (bin_len % 4) bad.push_back("BIN chunk length is not a multiple of 4");
    if (boff + 8 + bin_len != size) bad.push_back("BIN chunk does not end at the end of the file");
    if (boff + 8 + bin_len > size) return bad;
    bin = data + boff + 8;
  }
  json gl;
  try {
    gl = json::parse(js);
  } catch (const std::exception& e) {
    bad.push_back(fmt::format("JSON chunk does not parse: {}", e.what()));
    return bad;
  }
  try {
    if (gl.at("asset").at("version") != "2.0") bad.push_back("asset.version is not \"2.0\"");
    const auto& buffers = gl.at("buffers");
    if (buffers.size() != 1 || buffers[0].contains("uri")) bad.push_back("expected one buffer, the GLB BIN chunk");
    const size_t buf_len = buffers[0].at("byteLength").get<size_t>();
    if (buf_len > bin_len || bin_len - buf_len > 3)
      bad.push_back(fmt::format("buffer byteLength {} does not match the BIN chunk ({} bytes)", buf_len, bin_len));
    const auto& views = gl.at("bufferViews");
    for (size_t i = 0; i < views.size(); ++i) {
      const size_t off = views[i].value("byteOffset", 0), len = views[i].at("byteLength").get<size_t>();
      if (off + len > buf_len) bad.push_back(fmt::format("bufferView {} [{}, {}) is outside the buffer", i, off, off + len));
    }
    const auto& accs = gl.at("accessors");
    auto acc_floats = [&](int a) {
      std::vector<float> out;
      const auto& acc = accs.at(static_cast<size_t>(a));
      if (acc.at("componentType") != kFloat) return out;
      const auto& v = views.at(acc.at("bufferView").get<size_t>());
      const size_t off = v.value("byteOffset", 0) + acc.value("byteOffset", 0);
      const size_t n = acc.at("count").get<size_t>() * static_cast<size_t>(type_components(acc.at("type")));
      if (!bin || off + n * 4 > bin_len) return out;
      out.resize(n);
      std::memcpy(out.data(), bin + off, n * 4);
      return out;
    };
    for (size_t i = 0; i < accs.size(); ++i) {
      const auto& a = accs[i];
      const int comp = a.at("componentType").get<int>();
      const int nc = type_components(a.at("type").get<std::string>());
      const int64_t count = a.at("count").get<int64_t>();
      if (!component_size(comp)) { bad.push_back(fmt::format("accessor {}: bad componentType {}", i, comp)); continue; }
      if (!nc) { bad.push_back(fmt::format("accessor {}: bad type", i)); continue; }
      if (count < 1) bad.push_back(fmt::format("accessor {}: count {} < 1", i, count));
      const auto& v = views.at(a.at("bufferView").get<size_t>());
      const size_t off = a.value("byteOffset", 0);
      const size_t elem = static_cast<size_t>(component_size(comp) * nc);
      const size_t stride = v.value("byteStride", elem);
      if ((v.value("byteOffset", 0) + off) % static_cast<size_t>(component_size(comp)))
        bad.push_back(fmt::format("accessor {}: offset not aligned to its component size", i));
      if (off + (static_cast<size_t>(count) - 1) * stride + elem > v.at("byteLength").get<size_t>())
        bad.push_back(fmt::format("accessor {}: {} elements overrun bufferView", i, count));
      if (a.contains("min") && (a["min"].size() != static_cast<size_t>(nc) || a["max"].size() != static_cast<size_t>(nc)))
        bad.push_back(fmt::format("accessor {}: min/max have the wrong length", i));
    }
    // Node hierarchy: a forest.
    const auto& nodes = gl.at("nodes");
    std::vector<int> parent(nodes.size(), -1);
    for (size_t i = 0; i < nodes.size(); ++i)
      for (const auto& c : nodes[i].value("children", json::array())) {
        const size_t ci = c.get<size_t>();
        if (ci >= nodes.size()) { bad.push_back(fmt::format("node {}: child {} does not exist", i, ci)); continue; }
        if (parent[ci] >= 0) bad.push_back(fmt::format("node {} has two parents", ci));
        parent[ci] = static_cast<int>(i);
      }
    for (size_t i = 0; i < nodes.size(); ++i) {
      size_t steps = 0;
      for (int p = parent[i]; p >= 0; p = parent[static_cast<size_t>(p)])
        if (++steps > nodes.size()) { bad.push_back(fmt::format("node {} is in a cycle", i)); break; }
    }
    // Meshes: attribute counts, POSITION min/max, index range, normalized weights.
    for (const auto& m : gl.value("meshes", json::array()))
      for (const auto& prim : m.at("primitives")) {
        const auto& at = prim.at("attributes");
        const int pa = at.at("POSITION").get<int>();
        const int64_t nv = accs.at(static_cast<size_t>(pa)).at("count").get<int64_t>();
        if (!accs[static_cast<size_t>(pa)].contains("min")) bad.push_back("POSITION accessor lacks min/max");
        for (auto it = at.begin(); it != at.end(); ++it)
          if (accs.at(it.value().get<size_t>()).at("count").get<int64_t>() != nv)
            bad.push_back(fmt::format("attribute {} count differs from POSITION", it.key()));
        if (at.contains("WEIGHTS_0")) {
          const auto w = acc_floats(at["WEIGHTS_0"].get<int>());
          for (size_t v = 0; v + 3 < w.size(); v += 4)
            if (std::abs(w[v] + w[v + 1] + w[v + 2] + w[v + 3] - 1.f) > 2e-7f * 4) {
              bad.push_back(fmt::format("vertex {} skin weights do not sum to 1", v / 4));
              break;
            }
        }
        if (prim.contains("indices") && bin) {
          const auto& ia = accs.at(prim["indices"].get<size_t>());
          if (ia.at("componentType") == kUShort) {
            const auto& v = views.at(ia.at("bufferView").get<size_t>());
            const size_t off = v.value("byteOffset", 0) + ia.value("byteOffset", 0);
            for (int64_t k = 0; k < ia.at("count").get<int64_t>(); ++k) {
              uint16_t x;
              std::memcpy(&x, bin + off + static_cast<size_t>(k) * 2, 2);
              if (x >= nv) { bad.push_back(fmt::format("index {} = {} >= vertex count {}", k, x, nv)); break; }
            }
          }
        }
      }
    int n_joints = 0;
    for (const auto& s : gl.value("skins", json::array())) {
      n_joints += static_cast<int>(s.at("joints").size());
      for (const auto& j : s.at("joints"))
        if (j.get<size_t>() >= nodes.size()) bad.push_back("skin joint is not a node");
      if (s.contains("inverseBindMatrices")) {
        const auto& a = accs.at(s["inverseBindMatrices"].get<size_t>());
        if (a.at("type") != "MAT4" || a.at("count").get<size_t>() != s.at("joints").size())
          bad.push_back("inverseBindMatrices must be one MAT4 per joint");
      }
    }
    int n_channels = 0;
    int64_t n_keys = 0;
    double duration = 0;
    for (const auto& an : gl.value("animations", json::array())) {
      const auto& samplers = an.at("samplers");
      for (const auto& s : samplers) {
        const auto& in = accs.at(s.at("input").get<size_t>());
        if (!in.contains("min") || !in.contains("max")) bad.push_back("animation input accessor lacks min/max");
        const auto t = acc_floats(s.at("input").get<int>());
        for (size_t k = 1; k < t.size(); ++k)
          if (!(t[k] > t[k - 1])) { bad.push_back("animation key times are not strictly increasing"); break; }
        const auto& out = accs.at(s.at("output").get<size_t>());
        if (out.at("count") != in.at("count")) bad.push_back("sampler output count differs from its input count");
        n_keys = std::max<int64_t>(n_keys, in.at("count").get<int64_t>());
        if (!t.empty()) duration = std::max<double>(duration, t.back());
      }
      for (const auto& c : an.at("channels")) {
        ++n_channels;
        if (c.at("sampler").get<size_t>() >= samplers.size()) bad.push_back("channel sampler out of range");
        if (c.at("target").at("node").get<size_t>() >= nodes.size()) bad.push_back("channel target node out of range");
        const std::string path = c.at("target").at("path");
        const auto& out = accs.at(samplers.at(c.at("sampler").get<size_t>()).at("output").get<size_t>());
        if ((path == "rotation" && out.at("type") != "VEC4") || (path == "translation" && out.at("type") != "VEC3"))
          bad.push_back(fmt::format("channel {} output type does not fit its path", path));
      }
    }
    if (summary) {
      summary->n_nodes = static_cast<int>(nodes.size());
      summary->n_accessors = static_cast<int>(accs.size());
      summary->n_animations = static_cast<int>(gl.value("animations", json::array()).size());
      summary->n_channels = n_channels;
      summary->n_skins = static_cast<int>(gl.value("skins", json::array()).size());
      summary->n_joints = n_joints;
      summary->n_keyframes = n_keys;
      summary->duration = duration;
    }
  } catch (const std::exception& e) {
    bad.push_back(fmt::format("malformed glTF JSON: {}", e.what()));
  }
  return bad;
}

}  // namespace motion

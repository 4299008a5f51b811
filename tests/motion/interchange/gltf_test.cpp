#include "motion/interchange/gltf.h"

#include <catch2/catch.hpp>

#include <Eigen/Geometry>
#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "motion/io/npy.h"
#include "test_data.h"

using namespace motion;

namespace {
DoubleArray first_sample() {
  const auto dir = bipo_test::data_path("humanml3d-samples/new_joints");
  std::vector<std::string> files;
  for (const auto& e : std::filesystem::directory_iterator(dir)) files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  return read_npy_f64(files.front());
}

// Reads float accessor `a` of a GLB.
std::vector<float> accessor(const nlohmann::json& gl, const uint8_t* bin, int a) {
  const auto& acc = gl["accessors"][static_cast<size_t>(a)];
  const auto& view = gl["bufferViews"][acc["bufferView"].get<size_t>()];
  const int nc = acc["type"] == "SCALAR" ? 1 : acc["type"] == "VEC3" ? 3 : acc["type"] == "VEC4" ? 4 : 16;
  std::vector<float> out(acc["count"].get<size_t>() * static_cast<size_t>(nc));
  std::memcpy(out.data(), bin + view.value("byteOffset", 0) + acc.value("byteOffset", 0), out.size() * 4);
  return out;
}
}  // namespace

TEST_CASE("GLB export is structurally valid glTF 2.0", "[gltf][golden]") {
  const DoubleArray joints = first_sample();
  const auto glb = make_glb(Skeleton::t2m(), joints, 20.0);
  GlbSummary s;
  const auto problems = validate_glb(glb.data(), glb.size(), &s);
  for (const auto& p : problems) INFO(p);
  CHECK(problems.empty());
  CHECK(s.n_skins == 1);
  CHECK(s.n_joints == 22);
  CHECK(s.n_nodes == 23);          // 22 joints + the skinned mesh
  CHECK(s.n_animations == 1);
  CHECK(s.n_channels == 23);       // 22 rotations + root translation
  CHECK(s.n_keyframes == joints.dim(0));
  CHECK(s.duration == Approx((joints.dim(0) - 1) / 20.0));
}

TEST_CASE("GLB animation replays the input joints", "[gltf][golden]") {
  const auto& skel = Skeleton::t2m();
  const DoubleArray joints = first_sample();
  const auto glb = make_glb(skel, joints, 20.0);
  uint32_t jlen;
  std::memcpy(&jlen, glb.data() + 12, 4);
  const auto gl = nlohmann::json::parse(std::string(reinterpret_cast<const char*>(glb.data() + 20), jlen));
  const uint8_t* bin = glb.data() + 20 + jlen + 8;
  const auto& anim = gl["animations"][0];
  std::vector<std::vector<float>> rot(22);
  std::vector<float> root;
  for (const auto& c : anim["channels"]) {
    const int node = c["target"]["node"];
    const auto& smp = anim["samplers"][c["sampler"].get<size_t>()];
    if (c["target"]["path"] == "rotation") rot[static_cast<size_t>(node)] = accessor(gl, bin, smp["output"]);
    else root = accessor(gl, bin, smp["output"]);
  }
  double worst = 0;
  for (int64_t t = 0; t < joints.dim(0); ++t) {
    std::vector<Eigen::Matrix3d> g(22);
    std::vector<Eigen::Vector3d> p(22);
    for (int j = 0; j < 22; ++j) {
      const float* q = rot[static_cast<size_t>(j)].data() + t * 4;
      const Eigen::Matrix3d r = Eigen::Quaterniond(q[3], q[0], q[1], q[2]).normalized().toRotationMatrix();
      const auto& tr = gl["nodes"][static_cast<size_t>(j)]["translation"];
      const Eigen::Vector3d off(tr[0].get<double>(), tr[1].get<double>(), tr[2].get<double>());
      if (j == 0) {
        g[0] = r;
        p[0] = Eigen::Vector3d(root[static_cast<size_t>(t * 3)], root[static_cast<size_t>(t * 3 + 1)],
                               root[static_cast<size_t>(t * 3 + 2)]);
      } else {
        const int par = skel.parents[j];
        g[j] = g[par] * r;
        p[j] = p[par] + g[par] * off;
      }
      for (int k = 0; k < 3; ++k)
        worst = std::max(worst, std::abs(p[j][k] - joints.data[static_cast<size_t>((t * 22 + j) * 3 + k)]));
    }
  }
  CHECK(worst < 1e-4);
}

TEST_CASE("GLB validator catches broken files", "[gltf]") {
  std::vector<uint8_t> glb = make_glb(Skeleton::t2m(), first_sample(), 20.0);
  auto bad = glb;
  bad[0] = 'x';
  CHECK_FALSE(validate_glb(bad.data(), bad.size()).empty());
  bad = glb;
  bad.resize(bad.size() - 8);
  CHECK_FALSE(validate_glb(bad.data(), bad.size()).empty());
  CHECK_FALSE(validate_glb(glb.data(), 10).empty());
}

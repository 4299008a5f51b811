#include "motion/core/parts.h"

#include <catch2/catch.hpp>

#include <random>

#include "motion/core/error.h"
#include "motion/io/npy.h"
#include "sample_clips.h"
#include "test_data.h"

using namespace motion;

namespace {

// Half-open ranges [a, b) concatenated.
std::vector<int> ranges(std::initializer_list<std::pair<int, int>> rs) {
  std::vector<int> v;
  for (auto [a, b] : rs)
    for (int i = a; i < b; ++i) v.push_back(i);
  return v;
}

FloatArray random_features(int64_t T, int D, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> n(0.f, 1.f);
  FloatArray a({T, D});
  for (auto& x : a.data) x = n(rng);
  return a;
}

}  // namespace

TEST_CASE("t2m part index table matches bipo-model.md 1.2", "[parts]") {
  const PartLayout& L = PartLayout::t2m();
  REQUIRE(L.feature_dim == 263);
  REQUIRE(L.part_names ==
          std::vector<std::string>{"Root", "R_Leg", "L_Leg", "Backbone", "R_Arm", "L_Arm"});
  CHECK(L.indices[0] == ranges({{0, 4}, {193, 196}}));
  CHECK(L.indices[1] == ranges({{7, 10}, {73, 79}, {199, 202}, {16, 19}, {91, 97}, {208, 211},
                                {25, 28}, {109, 115}, {217, 220}, {34, 37}, {127, 133},
                                {226, 229}, {261, 263}}));
  CHECK(L.indices[2] == ranges({{4, 7}, {67, 73}, {196, 199}, {13, 16}, {85, 91}, {205, 208},
                                {22, 25}, {103, 109}, {214, 217}, {31, 34}, {121, 127},
                                {223, 226}, {259, 261}}));
  CHECK(L.indices[3] == ranges({{10, 13}, {79, 85}, {202, 205}, {19, 22}, {97, 103}, {211, 214},
                                {28, 31}, {115, 121}, {220, 223}, {37, 40}, {133, 139},
                                {229, 232}, {46, 49}, {151, 157}, {238, 241}}));
  CHECK(L.indices[4] == ranges({{28, 31}, {115, 121}, {220, 223}, {43, 46}, {145, 151},
                                {235, 238}, {52, 55}, {163, 169}, {244, 247}, {58, 61},
                                {175, 181}, {250, 253}, {64, 67}, {187, 193}, {256, 259}}));
  CHECK(L.indices[5] == ranges({{28, 31}, {115, 121}, {220, 223}, {40, 43}, {139, 145},
                                {232, 235}, {49, 52}, {157, 163}, {241, 244}, {55, 58},
                                {169, 175}, {247, 250}, {61, 64}, {181, 187}, {253, 256}}));
  // Every index once, joint 9 (28:31, 115:121, 220:223) three times: 287 slots.
  std::vector<int> count(263, 0);
  int total = 0;
  for (const auto& p : L.indices)
    for (int i : p) ++count[i], ++total;
  CHECK(total == 287);
  for (int i = 0; i < 263; ++i) {
    const bool j9 = (i >= 28 && i < 31) || (i >= 115 && i < 121) || (i >= 220 && i < 223);
    INFO("index " << i);
    CHECK(count[i] == (j9 ? 3 : 1));
  }
}

TEST_CASE("kit part layout is ParCo's kit mode", "[parts][kit]") {
  const PartLayout& L = PartLayout::kit();
  REQUIRE(L.feature_dim == 251);
  std::vector<int> dims;
  for (int p = 0; p < L.n_parts(); ++p) dims.push_back(L.part_dim(p));
  CHECK(dims == std::vector<int>{7, 62, 62, 48, 48, 48});
  // Joint j of 21: ric 4+3(j-1), rot6d 64+6(j-1), vel 184+3j; feet 247..250.
  CHECK(L.indices[0] == ranges({{0, 4}, {184, 187}}));
  CHECK(std::vector<int>(L.indices[1].begin(), L.indices[1].begin() + 12) ==
        ranges({{34, 37}, {124, 130}, {217, 220}}));  // joint 11
  CHECK(std::vector<int>(L.indices[1].end() - 2, L.indices[1].end()) == ranges({{249, 251}}));
  CHECK(std::vector<int>(L.indices[2].end() - 2, L.indices[2].end()) == ranges({{247, 249}}));
  const auto joint3 = ranges({{10, 13}, {76, 82}, {193, 196}});
  CHECK(std::vector<int>(L.indices[3].begin() + 24, L.indices[3].begin() + 36) == joint3);
  CHECK(std::vector<int>(L.indices[4].begin(), L.indices[4].begin() + 12) == joint3);
  CHECK(std::vector<int>(L.indices[5].begin(), L.indices[5].begin() + 12) == joint3);
  CHECK(&PartLayout::by_feature_dim(251) == &L);
  const FloatArray x = random_features(9, 251, 3);
  CHECK(sample_clips::max_abs_diff(merge_parts(split_parts(x, L), L), x) <= 1e-6);
}

TEST_CASE("split of the parity input equals whole2parts exactly", "[parts][golden]") {
  const FloatArray x = read_npy_f32(bipo_test::data_path("parity/vq_input.npy"));
  const auto parts = split_parts(x);
  const PartLayout& L = PartLayout::t2m();
  REQUIRE(parts.size() == 6u);
  for (int p = 0; p < 6; ++p) {
    INFO("part " << L.part_names[p]);
    const FloatArray want =
        read_npy_f32(bipo_test::data_path("parity/vq_parts_in_" + L.part_names[p] + ".npy"));
    REQUIRE(want.shape == Shape{1, 64, L.part_dim(p)});
    REQUIRE(parts[p].shape == Shape{64, L.part_dim(p)});
    CHECK(parts[p].data == want.data);  // bit-exact
  }
  const FloatArray merged = merge_parts(parts);
  const FloatArray want = read_npy_f32(bipo_test::data_path("parity/vq_input_merged.npy"));
  REQUIRE(merged.shape == want.shape);
  CHECK(sample_clips::max_abs_diff(merged, want) <= 1e-6);
  int64_t same = 0;
  for (int64_t i = 0; i < want.numel(); ++i) same += merged.data[i] == want.data[i];
  CHECK(same == want.numel());  // (L_Arm + R_Arm + Backbone) / 3 in float32, same order
}

TEST_CASE("merge of split is the identity up to the joint-9 average", "[parts]") {
  const FloatArray x = random_features(50, 263, 1);
  const FloatArray y = merge_parts(split_parts(x));
  REQUIRE(y.shape == x.shape);
  CHECK(sample_clips::max_abs_diff(x, y) <= 1e-6);
  // Batched [B, T, D] input works like a stack of [T, D].
  FloatArray b({2, 25, 263}, x.data);
  const auto bp = split_parts(b);
  CHECK(bp[3].shape == Shape{2, 25, 60});
  CHECK(merge_parts(bp).data == y.data);
  // When the three copies of joint 9 differ, merge averages them.
  auto parts = split_parts(x);
  parts[3].data[24] = 3.f;  // Backbone slot 2, ric x of joint 9
  parts[4].data[0] = 6.f;   // R_Arm slot 0
  parts[5].data[0] = 9.f;   // L_Arm slot 0
  CHECK(merge_parts(parts).data[28] == 6.f);
}

TEST_CASE("parts reject wrong shapes and unknown names", "[parts]") {
  CHECK_THROWS_WITH(split_parts(FloatArray({4, 251})),
                    Catch::Contains("[..., T, 263]") && Catch::Contains("(4, 251)"));
  auto parts = split_parts(random_features(4, 263, 2));
  parts[2] = FloatArray({4, 49});
  CHECK_THROWS_WITH(merge_parts(parts), Catch::Contains("L_Leg") && Catch::Contains("(4, 49)"));
  parts.pop_back();
  CHECK_THROWS_WITH(merge_parts(parts), Catch::Contains("expected 6 parts"));
  CHECK(PartLayout::t2m().part_index("Backbone") == 3);
  CHECK_THROWS_WITH(PartLayout::t2m().part_index("backbone"),
                    Catch::Contains("Root, R_Leg, L_Leg, Backbone, R_Arm, L_Arm"));
  CHECK_THROWS_AS(PartLayout::by_feature_dim(100), Error);
}

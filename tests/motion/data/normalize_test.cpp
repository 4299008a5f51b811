#include "motion/data/normalize.h"

#include <catch2/catch.hpp>

#include <cmath>

#include "motion/core/error.h"
#include "motion/io/npy.h"
#include "sample_clips.h"
#include "test_data.h"

using namespace motion;

namespace {

Normalizer sample_stats() {
  return Normalizer::load(bipo_test::data_path("humanml3d-samples/Mean.npy"),
                          bipo_test::data_path("humanml3d-samples/Std.npy"));
}

const int kGroups[8] = {0, 1, 3, 4, 67, 193, 259, 263};

}  // namespace

TEST_CASE("dataset Std is constant within each feature group (spec 12.7)", "[normalize][golden]") {
  const Normalizer n = sample_stats();
  REQUIRE(n.dim() == 263);
  const double want[7] = {0.012826, 0.016927, 0.153766, 0.122244, 0.299692, 0.019470, 0.355933};
  for (int g = 0; g < 7; ++g) {
    INFO("group " << g);
    for (int d = kGroups[g]; d < kGroups[g + 1]; ++d) CHECK(n.std.data[d] == n.std.data[kGroups[g]]);
    CHECK(n.std.data[kGroups[g]] == Approx(want[g]).margin(1e-6));
  }
  CHECK(n.mean.data[3] == Approx(0.938551).margin(1e-6));
}

TEST_CASE("normalize reproduces the parity input bit for bit", "[normalize][golden]") {
  const Normalizer n = sample_stats();
  const FloatArray raw = read_npy_f32(bipo_test::data_path("parity/vq_input_raw.npy"));
  const FloatArray want = read_npy_f32(bipo_test::data_path("parity/vq_input.npy"));
  const FloatArray got = n.normalize(raw);
  REQUIRE(got.shape == want.shape);
  CHECK(got.data == want.data);
  CHECK(sample_clips::max_abs_diff(n.denormalize(got), raw) <= 1e-5);
}

TEST_CASE("feat_bias divides the root and foot std only", "[normalize]") {
  const Normalizer n = sample_stats();
  const Normalizer b = n.with_feat_bias(5.0);
  for (int d = 0; d < 263; ++d) {
    INFO("dim " << d);
    const bool biased = d < 4 || d >= 259;
    CHECK(b.std.data[d] == (biased ? n.std.data[d] / 5.0f : n.std.data[d]));
    CHECK(b.mean.data[d] == n.mean.data[d]);
  }
  CHECK_THROWS_WITH(n.with_feat_bias(0.0), Catch::Contains("feat_bias"));
}

TEST_CASE("Normalizer save and load round trip", "[normalize]") {
  Normalizer n;
  n.mean = FloatArray({263});
  n.std = FloatArray({263});
  for (int d = 0; d < 263; ++d) n.mean.data[d] = 0.01f * d, n.std.data[d] = 1.0f + 0.5f * d;
  const std::string dir = bipo_test::temp_dir("normalize_roundtrip");
  n.save(dir + "/Mean.npy", dir + "/Std.npy");
  const Normalizer m = Normalizer::load(dir + "/Mean.npy", dir + "/Std.npy");
  CHECK(m.mean.data == n.mean.data);
  CHECK(m.std.data == n.std.data);
  FloatArray x({2, 263});
  for (int i = 0; i < x.numel(); ++i) x.data[i] = 0.1f * (i % 17);
  CHECK(sample_clips::max_abs_diff(m.denormalize(m.normalize(x)), x) <= 1e-5);
  CHECK_THROWS_WITH(m.normalize(FloatArray({2, 251})), Catch::Contains("[..., 263]"));
}

TEST_CASE("Normalizer load rejects bad statistics", "[normalize]") {
  const std::string dir = bipo_test::temp_dir("normalize_bad");
  write_npy(dir + "/m.npy", FloatArray({4}, {0, 0, 0, 0}));
  write_npy(dir + "/s3.npy", FloatArray({3}, {1, 1, 1}));
  write_npy(dir + "/s0.npy", FloatArray({4}, {1, 0, 1, 1}));
  CHECK_THROWS_WITH(Normalizer::load(dir + "/m.npy", dir + "/s3.npy"),
                    Catch::Contains("does not match") && Catch::Contains("(3,)"));
  CHECK_THROWS_WITH(Normalizer::load(dir + "/m.npy", dir + "/s0.npy"),
                    Catch::Contains("std[1] must be positive"));
  CHECK_THROWS_AS(Normalizer::load(dir + "/m.npy", dir + "/missing.npy"), Error);
}

TEST_CASE("StatsAccumulator computes HumanML3D's mean and grouped std", "[normalize][golden]") {
  const auto clips = sample_clips::load_all();
  StatsAccumulator acc;
  int64_t rows = 0;
  for (const auto& c : clips) acc.add(c.features), rows += c.features.dim(0);
  CHECK(acc.n_rows() == rows);
  const Normalizer n = acc.finish();
  REQUIRE(n.dim() == 263);
  // Independent two-pass reference over the concatenated rows.
  std::vector<double> mean(263, 0.0), sd(263, 0.0);
  for (const auto& c : clips)
    for (int64_t i = 0; i < c.features.numel(); ++i) mean[i % 263] += c.features.data[i];
  for (auto& m : mean) m /= static_cast<double>(rows);
  for (const auto& c : clips)
    for (int64_t i = 0; i < c.features.numel(); ++i) {
      const double e = c.features.data[i] - mean[i % 263];
      sd[i % 263] += e * e;
    }
  for (auto& s : sd) s = std::sqrt(s / static_cast<double>(rows));
  for (int d = 0; d < 263; ++d) CHECK(n.mean.data[d] == Approx(mean[d]).margin(1e-6));
  for (int g = 0; g < 7; ++g) {
    double s = 0;
    for (int d = kGroups[g]; d < kGroups[g + 1]; ++d) s += sd[d];
    s /= kGroups[g + 1] - kGroups[g];
    for (int d = kGroups[g]; d < kGroups[g + 1]; ++d)
      CHECK(n.std.data[d] == Approx(s).epsilon(1e-6));
  }
  // Splitting a clip across add() calls does not change the result.
  StatsAccumulator split;
  for (const auto& c : clips) {
    const int64_t h = c.features.dim(0) / 3;
    split.add(FloatArray({h, 263}, {c.features.data.begin(), c.features.data.begin() + h * 263}));
    split.add(FloatArray({c.features.dim(0) - h, 263},
                         {c.features.data.begin() + h * 263, c.features.data.end()}));
  }
  const Normalizer n2 = split.finish();
  CHECK(sample_clips::max_abs_diff(n2.mean, n.mean) <= 1e-7);
  CHECK(sample_clips::max_abs_diff(n2.std, n.std) <= 1e-7);
}

TEST_CASE("StatsAccumulator rejects bad input", "[normalize]") {
  CHECK_THROWS_WITH(StatsAccumulator(100), Catch::Contains("12 J - 1"));
  StatsAccumulator acc;
  CHECK_THROWS_WITH(acc.finish(), Catch::Contains("no rows"));
  CHECK_THROWS_WITH(acc.add(FloatArray({3, 251})), Catch::Contains("[N, 263]"));
  FloatArray x({2, 263});
  x.data[270] = std::nanf("");
  CHECK_THROWS_WITH(acc.add(x), Catch::Contains("row 1, dim 7"));
  StatsAccumulator kit(251);
  kit.add(FloatArray({2, 251}));
  CHECK(kit.finish().dim() == 251);
}

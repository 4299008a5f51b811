#include "motion/core/splice.h"

#include <catch2/catch.hpp>

#include "motion/core/error.h"

using namespace motion;

namespace {
FloatArray filled(int64_t T, int64_t D, float v) {
  FloatArray a({T, D});
  std::fill(a.data.begin(), a.data.end(), v);
  return a;
}
}  // namespace

TEST_CASE("splice keeps frames outside the edit and cross-fades inside", "[splice]") {
  const auto orig = filled(20, 3, 1.0f);
  const auto edit = filled(20, 3, 5.0f);
  const auto out = splice_edit(orig, edit, {{8, 16, {}}}, 2);
  for (int t = 0; t < 20; ++t) {
    const float v = out.data[t * 3];
    INFO("frame " << t);
    if (t < 8 || t >= 16) CHECK(v == 1.0f);
    if (t >= 10 && t < 14) CHECK(v == 5.0f);
  }
  CHECK(out.data[8 * 3] == Approx(1.0f + 4.0f / 3));  // w = 1/3
  CHECK(out.data[9 * 3] == Approx(1.0f + 8.0f / 3));  // w = 2/3
  CHECK(out.data[15 * 3] == Approx(1.0f + 4.0f / 3));
  // No blend at the motion's ends.
  const auto head = splice_edit(orig, edit, {{0, 5, {}}}, 2);
  CHECK(head.data[0] == 5.0f);
  CHECK(head.data[3 * 3] == Approx(1.0f + 8.0f / 3));
}

TEST_CASE("splice of a body-part edit touches only that part's dims", "[splice]") {
  const auto& L = PartLayout::t2m();
  const auto orig = filled(12, 263, 0.0f);
  const auto edit = filled(12, 263, 1.0f);
  const auto out = splice_edit(orig, edit, {{0, 12, {"L_Arm"}}}, 0);
  std::vector<bool> arm(263, false);
  for (int d : L.indices[L.part_index("L_Arm")]) arm[d] = true;
  for (int d = 0; d < 263; ++d) CHECK(out.data[5 * 263 + d] == (arm[d] ? 1.0f : 0.0f));
}

TEST_CASE("splice with a longer edit appends the new frames", "[splice]") {
  const auto out = splice_edit(filled(8, 2, 1.0f), filled(12, 2, 3.0f), {{4, 12, {}}}, 1);
  REQUIRE(out.dim(0) == 12);
  CHECK(out.data[3 * 2] == 1.0f);
  CHECK(out.data[4 * 2] == Approx(2.0f));  // w = 1/2 at the start border
  CHECK(out.data[11 * 2] == 3.0f);
}

TEST_CASE("splice rejects bad ranges and shapes", "[splice]") {
  CHECK_THROWS_WITH(splice_edit(filled(8, 2, 0), filled(8, 3, 0), {}, 0), Catch::Contains("same D"));
  CHECK_THROWS_WITH(splice_edit(filled(8, 2, 0), filled(8, 2, 0), {{4, 9, {}}}, 0), Catch::Contains("[4, 9)"));
  CHECK_THROWS_WITH(splice_edit(filled(8, 2, 0), filled(8, 2, 0), {{0, 4, {"Arm"}}}, 0), Catch::Contains("263"));
}

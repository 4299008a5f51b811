#include "motion/core/mirror.h"

#include <catch2/catch.hpp>

#include "motion/core/error.h"
#include "motion/core/features.h"
#include "sample_clips.h"

using namespace motion;
using sample_clips::max_abs_diff;
using sample_clips::to_double;

TEST_CASE("feature mirror is an exact involution (spec 12.5)", "[mirror][golden]") {
  for (const auto& c : sample_clips::load_all()) {
    INFO("clip " << c.id);
    const FloatArray m = mirror_features(c.features);
    CHECK(m.data != c.features.data);
    CHECK(mirror_features(m).data == c.features.data);
    CHECK(mirror_joints(mirror_joints(c.joints)).data == c.joints.data);
  }
}

TEST_CASE("feature mirror follows the rule table of spec 7.4", "[mirror]") {
  FloatArray f({1, 263});
  for (int i = 0; i < 263; ++i) f.data[i] = static_cast<float>(i + 1);
  const FloatArray m = mirror_features(f);
  CHECK(m.data[0] == -1.f);
  CHECK(m.data[1] == -2.f);
  CHECK(m.data[2] == 3.f);
  CHECK(m.data[3] == 4.f);
  // ric of joint 1 (4..6) <- -x, y, z of joint 2 (7..9)
  CHECK(m.data[4] == -8.f);
  CHECK(m.data[5] == 9.f);
  CHECK(m.data[6] == 10.f);
  // ric of joint 3 (10..12) stays, x negated
  CHECK(m.data[10] == -11.f);
  // rot6d of joint 1 (67..72) <- joint 2 (73..78) * (+, -, -, -, +, +)
  const float want_rot[6] = {74, -75, -76, -77, 78, 79};
  for (int k = 0; k < 6; ++k) CHECK(m.data[67 + k] == want_rot[k]);
  // local velocity of joint 0 (193..195) stays, x negated; joint 20 <- joint 21
  CHECK(m.data[193] == -194.f);
  CHECK(m.data[194] == 195.f);
  CHECK(m.data[193 + 60] == -(193 + 63 + 1.f));
  // foot contacts swap pairs
  CHECK(m.data[259] == 262.f);
  CHECK(m.data[260] == 263.f);
  CHECK(m.data[261] == 260.f);
  CHECK(m.data[262] == 261.f);
}

TEST_CASE("recovery commutes with mirroring on every sample clip (spec 12.5)", "[mirror][golden]") {
  for (const auto& c : sample_clips::load_all()) {
    INFO("clip " << c.id);
    const FloatArray a = recover_joints(mirror_features(c.features));
    CHECK(max_abs_diff(a, mirror_joints(recover_joints(c.features))) <= 1e-5);
    CHECK(max_abs_diff(a, mirror_joints(c.joints)) <= 1e-5);
    const DoubleArray ad = recover_joints(mirror_features(to_double(c.features)));
    CHECK(max_abs_diff(ad, mirror_joints(recover_joints(to_double(c.features)))) == 0.0);
  }
}

TEST_CASE("encoding is mirror-equivariant with a symmetric skeleton (spec 12.5)",
          "[mirror][golden]") {
  const Skeleton sym = Skeleton::t2m().with_symmetric_lengths();
  FeatureOptions opt;
  opt.skeleton = &sym;
  for (const auto& c : sample_clips::load_all()) {
    INFO("clip " << c.id);
    const DoubleArray F = to_double(c.features);
    const DoubleArray P0 = sample_clips::with_rebuilt_last_frame(F, to_double(c.joints), 22);
    // Retarget to the symmetric skeleton first, so the source is symmetric too.
    const DoubleArray P = forward_kinematics(sym, inverse_kinematics(sym, P0), [&] {
      DoubleArray root({P0.dim(0), 3});
      for (int64_t t = 0; t < P0.dim(0); ++t)
        for (int k = 0; k < 3; ++k) root.data[3 * t + k] = P0.data[t * 66 + k];
      return root;
    }());
    const DoubleArray a = extract_features(mirror_joints(P), opt);
    const DoubleArray b = mirror_features(extract_features(P, opt));
    CHECK(max_abs_diff(a, b) <= 1e-9);
    // With the dataset's asymmetric target the M clip is only approximately the mirror.
    const DoubleArray e = extract_features(mirror_joints(P0));
    const DoubleArray m = mirror_features(extract_features(P0));
    CHECK(max_abs_diff(e, m) > 1e-4);
  }
}

TEST_CASE("mirror_joints negates x and swaps left and right", "[mirror]") {
  FloatArray j({1, 22, 3});
  for (int i = 0; i < 66; ++i) j.data[i] = static_cast<float>(i);
  const FloatArray m = mirror_joints(j);
  CHECK(m.data[3 * 1] == -6.f);  // joint 1 <- joint 2, x negated
  CHECK(m.data[3 * 1 + 1] == 7.f);
  CHECK(m.data[3 * 9 + 2] == 29.f);
  CHECK_THROWS_WITH(mirror_joints(FloatArray({2, 21, 3})), Catch::Contains("(2, 21, 3)"));
  CHECK_THROWS_WITH(mirror_features(FloatArray({2, 262})), Catch::Contains("[N, 263]"));
}

TEST_CASE("kit feature mirror is an involution", "[mirror][kit]") {
  FloatArray f({3, 251});
  for (int i = 0; i < f.numel(); ++i) f.data[i] = static_cast<float>(i % 97) - 40.f;
  const FloatArray m = mirror_features(f, Skeleton::kit());
  CHECK(m.data != f.data);
  CHECK(mirror_features(m, Skeleton::kit()).data == f.data);
}

TEST_CASE("caption mirroring swaps direction words", "[mirror][caption]") {
  CHECK(mirror_caption("a man waves his left hand.") == "a man waves his right hand.");
  CHECK(mirror_caption("Turns LEFT, then right.") == "Turns RIGHT, then left.");
  CHECK(mirror_caption("Left foot first; right hand up!") == "Right foot first; left hand up!");
  CHECK(mirror_caption("walks in a clockwise circle") == "walks in a counterclockwise circle");
  CHECK(mirror_caption("spins Counterclockwise twice") == "spins Clockwise twice");
  CHECK(mirror_caption("turns anticlockwise") == "turns clockwise");
  CHECK(mirror_caption("turns counter-clockwise, slowly") == "turns clockwise, slowly");
  CHECK(mirror_caption("turns Anti-clockwise") == "turns Clockwise");
  CHECK(mirror_caption("turns counter clockwise") == "turns clockwise");
  CHECK(mirror_caption("steps leftward then rightwards") == "steps rightward then leftwards");
  CHECK(mirror_caption("the left-hand side") == "the right-hand side");
  CHECK(mirror_caption("(left)") == "(right)");
  CHECK(mirror_caption("he sits down right away") == "he sits down right away");
  CHECK(mirror_caption("all right, he jumps to the right") == "all right, he jumps to the left");
  CHECK(mirror_caption("bright lights and leftovers") == "bright lights and leftovers");
  CHECK(mirror_caption("") == "");
}

TEST_CASE("caption mirroring works on word/POS token fields", "[mirror][caption]") {
  CHECK(mirror_caption("a/DET man/NOUN kick/VERB with/ADP his/DET left/ADJ leg/NOUN") ==
        "a/DET man/NOUN kick/VERB with/ADP his/DET right/ADJ leg/NOUN");
  CHECK(mirror_caption("turn/VERB counterclockwise/ADV") == "turn/VERB clockwise/ADV");
  CHECK(mirror_caption("sit/VERB right/ADV away/ADV") == "sit/VERB right/ADV away/ADV");
  // A whole texts/ line: caption#tokens#start#end.
  CHECK(mirror_caption("a person turns right.#a/DET person/NOUN turn/VERB right/ADV#0.0#0.0") ==
        "a person turns left.#a/DET person/NOUN turn/VERB left/ADV#0.0#0.0");
  // Mirroring twice gives back the text when only invertible words occur.
  const std::string s = "Left, RIGHT, clockwise and counterclockwise";
  CHECK(mirror_caption(mirror_caption(s)) == s);
}

TEST_CASE("raw SMPL-H mirror swaps body and hand joints (spec 7.1)", "[mirror]") {
  FloatArray j({2, 52, 3});
  for (int i = 0; i < j.numel(); ++i) j.data[i] = static_cast<float>(i % 156);
  const FloatArray m = mirror_smplh_joints(j);
  CHECK(mirror_smplh_joints(m).data == j.data);
  CHECK(m.data[3 * 43] == -j.data[3 * 22]);       // right hand slot 43 <- left hand 22
  CHECK(m.data[3 * 37 + 1] == j.data[3 * 31 + 1]);  // 37 <- 31
  CHECK(m.data[3 * 15 + 2] == j.data[3 * 15 + 2]);  // head stays
  // The body part is mirror_joints on the t2m skeleton.
  FloatArray body({2, 22, 3});
  for (int t = 0; t < 2; ++t)
    for (int k = 0; k < 66; ++k) body.data[t * 66 + k] = j.data[t * 156 + k];
  const FloatArray mb = mirror_joints(body);
  for (int t = 0; t < 2; ++t)
    for (int k = 0; k < 66; ++k) CHECK(mb.data[t * 66 + k] == m.data[t * 156 + k]);
  CHECK(mirror_smplh_joints(body).data == mb.data);
  CHECK_THROWS_WITH(mirror_smplh_joints(FloatArray({2, 24, 3})), Catch::Contains("(2, 24, 3)"));
}

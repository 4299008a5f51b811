#include "motion/text/word_vectorizer.h"

#include <catch2/catch.hpp>

#include <fstream>

#include "motion/core/error.h"
#include "test_data.h"

using namespace motion;
using Catch::Matchers::Contains;

namespace {

std::string wv_dir() { return bipo_test::source_dir() + "/tests/data/word_vectors"; }

const std::vector<std::string> kWords = {"unk",  "sos",    "eos",     "walk",
                                         "left", "person", "forward", "h\xc3\xa9llo"};

void check_vectors(const WordVectors& wv) {
  REQUIRE(wv.size() == 8);
  REQUIRE(wv.dim() == 4);
  for (size_t i = 0; i < kWords.size(); ++i) {
    INFO(kWords[i]);
    const float* v = wv.find(kWords[i]);
    REQUIRE(v);
    for (int k = 0; k < 4; ++k) CHECK(v[k] == static_cast<float>(10 * i + k));
  }
  CHECK_FALSE(wv.contains("big"));  // in idx.pkl but not in words.pkl
}

int hot(const float* p) {
  int idx = -1, n = 0;
  for (int k = 0; k < kPosDim; ++k)
    if (p[k] == 1.0f) idx = k, ++n;
    else REQUIRE(p[k] == 0.0f);
  REQUIRE(n == 1);
  return idx;
}

}  // namespace

TEST_CASE("word vectors load from the official pickle layout", "[word_vectorizer]") {
  check_vectors(WordVectors::load(wv_dir(), "p2"));
  check_vectors(WordVectors::load(wv_dir(), "p4"));
  const auto idx = read_pickle_str_int_dict(wv_dir() + "/p4_idx.pkl");
  CHECK(idx.at("huge") == (int64_t{1} << 40));
  CHECK(idx.at("neg") == -3);
  CHECK(idx.at("big") == 70000);
}

TEST_CASE("word vectors load from the text layout", "[word_vectorizer]") {
  check_vectors(WordVectors::load(wv_dir(), "txt"));
}

TEST_CASE("word vector loading errors name the files", "[word_vectorizer]") {
  CHECK_THROWS_WITH(WordVectors::load(wv_dir(), "nope"), Contains("nope_data.npy"));
  const auto dir = bipo_test::temp_dir("wv_bad");
  std::ofstream(dir + "/bad_words.pkl", std::ios::binary) << "\x80\x04" "c__builtin__\neval\n.";
  CHECK_THROWS_WITH(read_pickle_str_list(dir + "/bad_words.pkl"),
                    Contains("bad_words.pkl': pickle offset 2: global '__builtin__.eval' is "
                             "not allowed (opcode 0x63 GLOBAL"));
  std::ofstream(dir + "/trunc.pkl", std::ios::binary) << "\x80\x04X\x10\x00\x00\x00ab";
  CHECK_THROWS_WITH(read_pickle_str_list(dir + "/trunc.pkl"), Contains("unexpected end of data"));
  CHECK_THROWS_WITH(read_pickle_str_list(wv_dir() + "/p4_idx.pkl"), Contains("expected a pickled list"));
}

TEST_CASE("POS and VIP categories follow word_vectorizer.py", "[word_vectorizer]") {
  CHECK(pos_index("VERB") == 0);
  CHECK(pos_index("ADV") == 8);
  CHECK(pos_index("Desc_VIP") == 13);
  CHECK(pos_index("PROPN") == kPosOther);
  CHECK(pos_index("") == kPosOther);
  CHECK(vip_category("left") == "Loc_VIP");
  CHECK(vip_category("thigh") == "Body_VIP");
  CHECK(vip_category("basketball") == "Obj_VIP");
  CHECK(vip_category("climb") == "Act_VIP");
  CHECK(vip_category("sadly") == "Desc_VIP");
  CHECK(vip_category("person") == "");
}

TEST_CASE("caption tokens become wrapped and padded evaluator inputs", "[word_vectorizer]") {
  const auto wv = WordVectors::load(wv_dir(), "txt");
  const auto f = text_features(wv, {"person/NOUN", "walk/VERB", "forward/ADV", "zebra/NOUN", "left/ADJ"});
  CHECK(f.sent_len == 7);
  REQUIRE(f.word_embs.shape == Shape{22, 4});
  REQUIRE(f.pos_ohot.shape == Shape{22, 15});
  auto row = [&](int i) { return f.word_embs.data[i * 4]; };
  auto pos = [&](int i) { return hot(f.pos_ohot.ptr() + i * kPosDim); };
  // sos, person, walk, forward, zebra (OOV -> unk), left, eos, then unk padding.
  CHECK(row(0) == 10.0f);
  CHECK(pos(0) == kPosOther);
  CHECK(row(1) == 50.0f);
  CHECK(pos(1) == 1);  // NOUN
  CHECK(row(2) == 30.0f);
  CHECK(pos(2) == 12);  // walk is an Act_VIP word whatever its POS
  CHECK(pos(3) == 9);   // forward: Loc_VIP
  CHECK(row(4) == 0.0f);
  CHECK(pos(4) == kPosOther);  // OOV words always get OTHER
  CHECK(pos(5) == 9);
  CHECK(row(6) == 20.0f);
  for (int i = 7; i < 22; ++i) {
    CHECK(row(i) == 0.0f);
    CHECK(pos(i) == kPosOther);
  }
  // More than 20 tokens: cut to 20, then sos/eos: 22 slots, no padding.
  std::vector<std::string> many(25, "person/NOUN");
  const auto g = text_features(wv, many);
  CHECK(g.sent_len == 22);
  CHECK(g.word_embs.data[21 * 4] == 20.0f);  // eos last
}

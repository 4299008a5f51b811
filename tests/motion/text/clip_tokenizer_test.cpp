#include "motion/text/clip_tokenizer.h"

#include <catch2/catch.hpp>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "motion/core/error.h"
#include "motion/io/file.h"
#include "motion/io/npy.h"
#include "test_data.h"

using namespace motion;

namespace {

// captions.txt: split on '\n' only, drop the empty string after the final LF, keep whitespace.
std::vector<std::string> read_captions(const std::string& path) {
  const auto bytes = read_file(path);
  std::string text(bytes.begin(), bytes.end());
  std::vector<std::string> lines;
  size_t pos = 0;
  while (pos < text.size()) {
    size_t eol = text.find('\n', pos);
    if (eol == std::string::npos) eol = text.size();
    lines.push_back(text.substr(pos, eol - pos));
    pos = eol + 1;
  }
  return lines;
}

nlohmann::json read_json(const std::string& path) {
  std::ifstream f(path);
  REQUIRE(f);
  return nlohmann::json::parse(f);
}

const ClipTokenizer& tokenizer() {
  static const ClipTokenizer tok(bipo_test::data_path("clip/bpe_simple_vocab_16e6.txt.gz"));
  return tok;
}

// Lines whose expected ids our ftfy subset cannot reproduce. Keep empty unless a line is
// known to need ftfy machinery we do not implement; each entry needs a reason.
const std::set<int> kKnownDeviations = {};

}  // namespace

TEST_CASE("clip tokenizer vocabulary has CLIP's layout", "[clip_tokenizer]") {
  const auto& tok = tokenizer();
  CHECK(tok.vocab_size() == ClipTokenizer::kVocabSize);
  CHECK(tok.token_string(0) == "!");
  CHECK(tok.token_string(256) == "!</w>");
  CHECK(tok.token_string(ClipTokenizer::kSot) == "<|startoftext|>");
  CHECK(tok.token_string(ClipTokenizer::kEot) == "<|endoftext|>");
  CHECK_THROWS_WITH(tok.token_string(49408),
                    Catch::Contains("49408") && Catch::Contains("[0, 49408)"));
}

TEST_CASE("clip tokenizer matches the reference bpe ids on every fixture line",
          "[clip_tokenizer][golden]") {
  const auto lines = read_captions(bipo_test::data_path("fixtures/clip_tokenizer/captions.txt"));
  const auto expected = read_json(bipo_test::data_path("fixtures/clip_tokenizer/bpe_ids.json"));
  const auto stages = read_json(bipo_test::data_path("fixtures/clip_tokenizer/stages.json"));
  REQUIRE(lines.size() == 250);
  REQUIRE(expected.size() == lines.size());
  int n_match = 0;
  std::vector<int> mismatched;
  for (size_t i = 0; i < lines.size(); ++i) {
    const auto ids = tokenizer().encode(lines[i]);
    const auto want = expected[i].get<std::vector<int>>();
    if (ids == want) {
      ++n_match;
      continue;
    }
    mismatched.push_back(static_cast<int>(i));
    if (kKnownDeviations.count(static_cast<int>(i))) continue;
    INFO("line " << i << " [" << stages[i]["tag"].get<std::string>() << "] '" << lines[i] << "'");
    INFO("cleaned ours '" << clip_clean_text(lines[i]) << "' ref '"
                          << stages[i]["cleaned"].get<std::string>() << "'");
    CHECK(ids == want);
  }
  WARN("clip tokenizer: " << n_match << " of " << lines.size() << " lines match exactly");
  // A line listed as a deviation that now matches should be removed from the list.
  for (int i : kKnownDeviations) CHECK(std::count(mismatched.begin(), mismatched.end(), i) == 1);
}

TEST_CASE("clip tokenizer cleaning and pieces match the reference stages",
          "[clip_tokenizer][golden]") {
  const auto lines = read_captions(bipo_test::data_path("fixtures/clip_tokenizer/captions.txt"));
  const auto stages = read_json(bipo_test::data_path("fixtures/clip_tokenizer/stages.json"));
  REQUIRE(stages.size() == lines.size());
  for (size_t i = 0; i < lines.size(); ++i) {
    if (kKnownDeviations.count(static_cast<int>(i))) continue;
    INFO("line " << i << " '" << lines[i] << "'");
    CHECK(clip_fix_text(lines[i]) == stages[i]["after_ftfy"].get<std::string>());
    const std::string cleaned = clip_clean_text(lines[i]);
    CHECK(cleaned == stages[i]["cleaned"].get<std::string>());
    CHECK(clip_pre_tokenize(cleaned) == stages[i]["pieces"].get<std::vector<std::string>>());
  }
}

TEST_CASE("clip tokenize pads and truncates as clip.tokenize", "[clip_tokenizer][golden]") {
  const auto lines = read_captions(bipo_test::data_path("fixtures/clip_tokenizer/captions.txt"));
  const auto expected = read_npy_i64(bipo_test::data_path("fixtures/clip_tokenizer/tokens_77.npy"));
  REQUIRE(expected.shape == Shape{250, 77});
  const auto all = tokenizer().tokenize(lines);
  REQUIRE(all.size() == expected.data.size());
  for (size_t i = 0; i < lines.size(); ++i) {
    if (kKnownDeviations.count(static_cast<int>(i))) continue;
    INFO("line " << i << " '" << lines[i] << "'");
    const std::vector<int64_t> got(all.begin() + i * 77, all.begin() + (i + 1) * 77);
    const std::vector<int64_t> want(expected.data.begin() + i * 77,
                                    expected.data.begin() + (i + 1) * 77);
    CHECK(got == want);
  }
  // Line 198 has 208 BPE ids: without truncation it must be refused.
  CHECK_THROWS_WITH(tokenizer().tokenize(lines[198], 77, false), Catch::Contains("too long"));
}

TEST_CASE("clip tokenizer handles edge cases", "[clip_tokenizer]") {
  const auto& tok = tokenizer();
  // Empty and whitespace-only text: SOT, EOT, zeros.
  const auto empty = tok.tokenize(" \t\u00a0");
  CHECK(empty[0] == ClipTokenizer::kSot);
  CHECK(empty[1] == ClipTokenizer::kEot);
  CHECK(empty[2] == 0);
  CHECK(tok.encode("").empty());
  // decode(encode(x)) gives the cleaned words back, each followed by a space.
  CHECK(tok.decode(tok.encode("A person WALKS forward.")) == "a person walks forward . ");
  // The BPE cache returns the same ids on a second call.
  CHECK(tok.encode("somersault somersault") == tok.encode("somersault somersault"));
  CHECK(clip_pre_tokenize("it's 123 ok!?") ==
        std::vector<std::string>{"it", "'s", "1", "2", "3", "ok", "!?"});
  CHECK(html_unescape("&amp;amp; &notit; &#x27; &#128; &#0;") == "&amp; \u00acit; ' \u20ac \ufffd");
  CHECK_THROWS_WITH(tok.encode("bad \xff byte"), Catch::Contains("invalid UTF-8 at byte 4"));
  CHECK_THROWS_WITH(ClipTokenizer("/nonexistent/vocab.txt.gz"),
                    Catch::Contains("/nonexistent/vocab.txt.gz"));
}

TEST_CASE("clip_fix_text matches ftfy 6.3.1 on repair cases", "[clip_tokenizer][golden]") {
  // Expected values from ftfy.fix_text 6.3.1 (default settings).
  struct Case {
    const char* in;
    const char* want;
  };
  const Case cases[] = {
      {u8"s\u00c3\u00b3 fast", u8"s\u00f3 fast"},
      {u8"P&EACUTE;REZ walks", u8"P\u00c9REZ walks"},
      {u8"&ntilde; &NTILDE; &nTILDE;", u8"\u00f1 \u00d1 &nTILDE;"},
      {u8"\u201chi\u201d",
       u8"\x22"
       "hi\x22"
       ""},
      {u8"\uff35\uff80\uff70\uff9d", u8"U\u30bf\u30fc\u30f3"},
      {u8"the caf\u00c3\u00a9 and na\u00efve", u8"the caf\u00e9 and na\u00efve"},
      {u8"\x1b"
       "[36mblue\x1b"
       "[0m",
       u8"blue"},
      {u8"a\u0085b", u8"a\u2026b"},
      {u8"\u00e2\u20ac\u0153quoted\u00e2\u20ac\u009d",
       u8"\x22"
       "quoted\x22"
       ""},
      {u8"\u00c3\u00a9\u00c3\u00a9<b>", u8"\u00e9\u00e9<b>"},
      {u8"x &amp;lt; y", u8"x < y"},
      {u8"&#x1F600; smile", u8"\U0001f600 smile"},
      {u8"&#65;&#x42; &#xZZ; &#9999999999;", u8"AB &#xZZ; \ufffd"},
      {u8"\ufb03 \u0132 \u01c4", u8"ffi IJ D\u017d"},
      {u8"tab\x09"
       "and\x0b"
       "vt\x0c"
       "",
       u8"tab\x09"
       "andvt\x0c"
       ""},
      {u8"\u00c3\u00bc ber", u8"\u00fc ber"},
      {u8"\u00c3\u0153BER fast", u8"\u00dcBER fast"},
      {u8"na\u0131ve", u8"na\u0131ve"},
      {u8"e\u0301\u0323", u8"\u1eb9\u0301"},
      {u8"&AMP; &LT;3 &COPY;", u8"& <3 \u00a9"},
      {u8"line one\x0a"
       "line <two>\x0a"
       "&amp; three",
       u8"line one\x0a"
       "line <two>\x0a"
       "&amp; three"},
      {u8"\u2018single\u2019 \u201a low", u8"'single' ' low"},
      {u8"a\u200bb\ufeffc", u8"a\u200bbc"},
      {u8"\u00d0\u00bf\u00d1\u20ac\u00d0\u00b8\u00d0\u00b2\u00d0\u00b5\u00d1\u201a",
       u8"\u043f\u0440\u0438\u0432\u0435\u0442"},
      {u8"\u00ef\u00bc\u00a1", u8"A"},
      {u8"\u00e2\u0080\u0099s", u8"'s"},
  };
  for (const auto& c : cases) {
    INFO("input '" << c.in << "'");
    CHECK(clip_fix_text(c.in) == c.want);
  }
  // Known deviation: ftfy's restore_byte_a0 (mojibake whose U+00A0 byte became a space, as in
  // "voil\u00c3  le" -> "voil\u00e0 le") is not implemented; such text is left unchanged.
  CHECK(clip_fix_text(u8"voil\u00c3  le travail") == u8"voil\u00c3  le travail");
}

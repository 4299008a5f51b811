#include "motion/text/clip_tokenizer.h"

#include <algorithm>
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

// The fixture's three views of the same lines: captions.txt, bpe_ids.json (one list per line)
// and tokens_77.npy ([n_lines, context]). Sizes come from the files, never from literals, so a
// fixture regenerated with other captions passes unchanged.
struct TokenizerFixture {
  std::vector<std::string> lines;
  nlohmann::json bpe_ids;
  IntArray tokens;     // [n_lines, context]
  size_t context() const { return static_cast<size_t>(tokens.shape.at(1)); }
  // Lines whose raw BPE ids do not fit between SOT and EOT (clip.tokenize truncates them).
  std::vector<size_t> truncated() const {
    std::vector<size_t> out;
    for (size_t i = 0; i < bpe_ids.size(); ++i)
      if (bpe_ids[i].size() + 2 > context()) out.push_back(i);
    return out;
  }
  size_t longest() const {
    size_t best = 0;
    for (size_t i = 1; i < bpe_ids.size(); ++i)
      if (bpe_ids[i].size() > bpe_ids[best].size()) best = i;
    return best;
  }
};

const TokenizerFixture& fixture() {
  static const TokenizerFixture f = [] {
    TokenizerFixture x;
    x.lines = read_captions(bipo_test::data_path("fixtures/clip_tokenizer/captions.txt"));
    x.bpe_ids = read_json(bipo_test::data_path("fixtures/clip_tokenizer/bpe_ids.json"));
    x.tokens = read_npy_i64(bipo_test::data_path("fixtures/clip_tokenizer/tokens_77.npy"));
    return x;
  }();
  return f;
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
  const auto& fx = fixture();
  const auto& lines = fx.lines;
  const auto& expected = fx.bpe_ids;
  const auto stages = read_json(bipo_test::data_path("fixtures/clip_tokenizer/stages.json"));
  // The three files describe the same lines: one bpe_ids entry and one tokens_77 row per line.
  REQUIRE(!lines.empty());
  REQUIRE(fx.tokens.shape.size() == 2);
  REQUIRE(lines.size() == static_cast<size_t>(fx.tokens.shape[0]));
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
  const auto& fx = fixture();
  const auto& lines = fx.lines;
  const auto stages = read_json(bipo_test::data_path("fixtures/clip_tokenizer/stages.json"));
  REQUIRE(stages.size() == lines.size());
  REQUIRE(fx.bpe_ids.size() == lines.size());
  const auto truncated = fx.truncated();
  for (size_t i = 0; i < lines.size(); ++i) {
    // stages.json's bookkeeping agrees with bpe_ids.json and the context of tokens_77.npy.
    INFO("line " << i);
    CHECK(stages[i]["n_bpe"].get<size_t>() == fx.bpe_ids[i].size());
    CHECK(stages[i]["truncated"].get<bool>() ==
          (std::count(truncated.begin(), truncated.end(), i) == 1));
    if (kKnownDeviations.count(static_cast<int>(i))) continue;
    INFO("line " << i << " '" << lines[i] << "'");
    CHECK(clip_fix_text(lines[i]) == stages[i]["after_ftfy"].get<std::string>());
    const std::string cleaned = clip_clean_text(lines[i]);
    CHECK(cleaned == stages[i]["cleaned"].get<std::string>());
    CHECK(clip_pre_tokenize(cleaned) == stages[i]["pieces"].get<std::vector<std::string>>());
  }
}

TEST_CASE("clip tokenize pads and truncates as clip.tokenize", "[clip_tokenizer][golden]") {
  const auto& fx = fixture();
  const auto& lines = fx.lines;
  const auto& expected = fx.tokens;
  REQUIRE(expected.shape.size() == 2);
  const size_t ctx = fx.context();
  REQUIRE(expected.shape == Shape{static_cast<int64_t>(lines.size()), static_cast<int64_t>(ctx)});
  REQUIRE(fx.bpe_ids.size() == lines.size());
  const auto all = tokenizer().tokenize(lines, static_cast<int>(ctx));
  REQUIRE(all.size() == expected.data.size());
  for (size_t i = 0; i < lines.size(); ++i) {
    if (kKnownDeviations.count(static_cast<int>(i))) continue;
    INFO("line " << i << " '" << lines[i] << "'");
    const std::vector<int64_t> got(all.begin() + i * ctx, all.begin() + (i + 1) * ctx);
    const std::vector<int64_t> want(expected.data.begin() + i * ctx,
                                    expected.data.begin() + (i + 1) * ctx);
    CHECK(got == want);
  }
  // The rows agree with bpe_ids.json: SOT, the first ctx - 2 ids, EOT, zeros; a truncated line
  // (more than ctx - 2 ids) keeps ctx - 1 of them and has EOT in the last slot.
  const auto truncated = fx.truncated();
  for (size_t i = 0; i < lines.size(); ++i) {
    const auto ids = fx.bpe_ids[i].get<std::vector<int64_t>>();
    const bool cut = std::count(truncated.begin(), truncated.end(), i) == 1;
    const size_t n_kept = cut ? ctx - 2 : ids.size();
    std::vector<int64_t> row(ctx, 0);
    row[0] = ClipTokenizer::kSot;
    std::copy(ids.begin(), ids.begin() + n_kept, row.begin() + 1);
    row[n_kept + 1] = ClipTokenizer::kEot;
    INFO("line " << i << " (" << ids.size() << " bpe ids)");
    CHECK(std::vector<int64_t>(expected.data.begin() + i * ctx,
                               expected.data.begin() + (i + 1) * ctx) == row);
  }
  // Every truncated line, and the longest line above all, is refused without truncation.
  const size_t longest = fx.longest();
  REQUIRE(fx.bpe_ids[longest].size() + 2 > ctx);
  CHECK(std::count(truncated.begin(), truncated.end(), longest) == 1);
  for (size_t i : truncated) {
    if (kKnownDeviations.count(static_cast<int>(i))) continue;
    INFO("line " << i << " has " << fx.bpe_ids[i].size() << " bpe ids");
    CHECK_THROWS_WITH(tokenizer().tokenize(lines[i], static_cast<int>(ctx), false),
                      Catch::Contains("too long"));
  }
  CHECK_THROWS_WITH(tokenizer().tokenize(lines[longest], static_cast<int>(ctx), false),
                    Catch::Contains("too long"));
  // A line that just fits (exactly ctx - 2 ids, when the fixture has one) is accepted as is.
  for (size_t i = 0; i < lines.size(); ++i)
    if (fx.bpe_ids[i].size() + 2 == ctx && !kKnownDeviations.count(static_cast<int>(i)))
      CHECK_NOTHROW(tokenizer().tokenize(lines[i], static_cast<int>(ctx), false));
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

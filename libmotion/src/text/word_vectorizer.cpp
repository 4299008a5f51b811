#include "motion/text/word_vectorizer.h"

#include <fmt/format.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <unordered_map>
#include <utility>

#include "motion/core/error.h"
#include "motion/io/file.h"
#include "motion/io/npy.h"

namespace motion {

namespace {

// utils/word_vectorizer.py. 'dance' appears twice in Act_list there; harmless.
const std::vector<std::pair<std::string, std::vector<std::string>>>& vip_lists() {
  static const std::vector<std::pair<std::string, std::vector<std::string>>> lists = {
      {"Loc_VIP",
       {"left", "right", "clockwise", "counterclockwise", "anticlockwise", "forward", "back",
        "backward", "up", "down", "straight", "curve"}},
      {"Body_VIP",
       {"arm", "chin", "foot", "feet", "face", "hand", "mouth", "leg", "waist", "eye", "knee",
        "shoulder", "thigh"}},
      {"Obj_VIP",
       {"stair", "dumbbell", "chair", "window", "floor", "car", "ball", "handrail", "baseball",
        "basketball"}},
      {"Act_VIP",
       {"walk", "run", "swing", "pick", "bring", "kick", "put", "squat", "throw", "hop", "dance",
        "jump", "turn", "stumble", "dance", "stop", "sit", "lift", "lower", "raise", "wash",
        "stand", "kneel", "stroll", "rub", "bend", "balance", "flap", "jog", "shuffle", "lean",
        "rotate", "spin", "spread", "climb"}},
      {"Desc_VIP",
       {"slowly", "carefully", "fast", "careful", "slow", "quickly", "happy", "angry", "sad",
        "happily", "angrily", "sadly"}},
  };
  return lists;
}

// ---- restricted unpickler ----

struct PickleValue;
using PickleList = std::vector<PickleValue>;
using PickleDict = std::vector<std::pair<PickleValue, PickleValue>>;

struct PickleValue {
  enum class Kind { kMark, kStr, kInt, kList, kDict, kNone };
  PickleValue(Kind k = Kind::kNone) : kind(k) {}  // NOLINT: implicit, for push({Kind})
  Kind kind;
  std::string s;
  int64_t i = 0;
  std::shared_ptr<PickleList> list;
  std::shared_ptr<PickleDict> dict;
};

class Unpickler {
 public:
  Unpickler(std::vector<uint8_t> bytes, std::string what)
      : b_(std::move(bytes)), what_(std::move(what)) {}

  PickleValue run() {
    while (true) {
      const uint8_t op = u8();
      switch (op) {
        case 0x80: u8(); break;              // PROTO
        case 0x95: take(8); break;           // FRAME (length only)
        case '(': push({PickleValue::Kind::kMark}); break;
        case ']': push(new_list()); break;   // EMPTY_LIST
        case '}': push(new_dict()); break;   // EMPTY_DICT
        case 'l': { auto items = pop_mark(); auto v = new_list(); *v.list = items; push(v); break; }
        case 'd': { auto items = pop_mark(); auto v = new_dict(); set_items(*v.dict, items); push(v); break; }
        case 'N': push({PickleValue::Kind::kNone}); break;
        case 'a': { auto x = pop(); list_top().push_back(x); break; }
        case 'e': { auto items = pop_mark(); auto& l = list_top(); l.insert(l.end(), items.begin(), items.end()); break; }
        case 's': { auto v = pop(); auto k = pop(); dict_top().emplace_back(k, v); break; }
        case 'u': { auto items = pop_mark(); set_items(dict_top(), items); break; }
        case 'X': push(str(le(4))); break;     // BINUNICODE
        case 0x8c: push(str(le(1))); break;    // SHORT_BINUNICODE
        case 0x8d: push(str(le(8))); break;    // BINUNICODE8
        case 'T': push(str(le(4))); break;     // BINSTRING (Python 2 str)
        case 'U': push(str(le(1))); break;     // SHORT_BINSTRING
        case 'B': push(str(le(4))); break;     // BINBYTES
        case 'C': push(str(le(1))); break;     // SHORT_BINBYTES
        case 'J': push(integer(static_cast<int32_t>(le(4)))); break;  // BININT
        case 'K': push(integer(le(1))); break;                        // BININT1
        case 'M': push(integer(le(2))); break;                        // BININT2
        case 0x8a: push(long1()); break;                              // LONG1
        case 0x88: push(integer(1)); break;                           // NEWTRUE
        case 0x89: push(integer(0)); break;                           // NEWFALSE
        case 0x94: memo_.push_back(top()); break;                     // MEMOIZE
        case 'q': put(le(1)); break;                                  // BINPUT
        case 'r': put(le(4)); break;                                  // LONG_BINPUT
        case 'h': get(le(1)); break;                                  // BINGET
        case 'j': get(le(4)); break;                                  // LONG_BINGET
        case '.': return pop();                                       // STOP
        default:
          throw Error(fmt::format("'{}': unsupported pickle opcode 0x{:02x} at byte {} (only "
                                  "str, int, list and dict are accepted)",
                                  what_, op, pos_ - 1));
      }
    }
  }

 private:
  [[noreturn]] void fail(const std::string& m) const {
    throw Error(fmt::format("'{}': bad pickle at byte {}: {}", what_, pos_, m));
  }
  uint8_t u8() {
    if (pos_ >= b_.size()) fail("unexpected end of data");
    return b_[pos_++];
  }
  const uint8_t* take(size_t n) {
    if (n > b_.size() - pos_) fail("unexpected end of data");
    const uint8_t* p = b_.data() + pos_;
    pos_ += n;
    return p;
  }
  uint64_t le(size_t n) {
    const uint8_t* p = take(n);
    uint64_t v = 0;
    for (size_t k = 0; k < n; ++k) v |= static_cast<uint64_t>(p[k]) << (8 * k);
    return v;
  }
  PickleValue str(uint64_t n) {
    const uint8_t* p = take(static_cast<size_t>(n));
    PickleValue v{PickleValue::Kind::kStr};
    v.s.assign(reinterpret_cast<const char*>(p), static_cast<size_t>(n));
    return v;
  }
  static PickleValue integer(int64_t i) {
    PickleValue v{PickleValue::Kind::kInt};
    v.i = i;
    return v;
  }
  PickleValue long1() {
    const size_t n = u8();
    if (n > 8) fail("integer wider than 64 bits");
    const uint8_t* p = take(n);
    uint64_t v = 0;
    for (size_t k = 0; k < n; ++k) v |= static_cast<uint64_t>(p[k]) << (8 * k);
    if (n > 0 && n < 8 && (p[n - 1] & 0x80)) v |= ~uint64_t{0} << (8 * n);  // sign-extend
    return integer(static_cast<int64_t>(v));
  }
  static PickleValue new_list() {
    PickleValue v{PickleValue::Kind::kList};
    v.list = std::make_shared<PickleList>();
    return v;
  }
  static PickleValue new_dict() {
    PickleValue v{PickleValue::Kind::kDict};
    v.dict = std::make_shared<PickleDict>();
    return v;
  }
  void set_items(PickleDict& d, const std::vector<PickleValue>& items) {
    if (items.size() % 2) fail("odd number of dict items");
    for (size_t k = 0; k < items.size(); k += 2) d.emplace_back(items[k], items[k + 1]);
  }
  void push(PickleValue v) { stack_.push_back(std::move(v)); }
  PickleValue& top() {
    if (stack_.empty()) fail("stack underflow");
    return stack_.back();
  }
  PickleValue pop() {
    PickleValue v = top();
    stack_.pop_back();
    return v;
  }
  std::vector<PickleValue> pop_mark() {
    auto it = std::find_if(stack_.rbegin(), stack_.rend(),
                           [](const PickleValue& v) { return v.kind == PickleValue::Kind::kMark; });
    if (it == stack_.rend()) fail("no mark on the stack");
    const size_t mark = static_cast<size_t>(stack_.rend() - it) - 1;
    std::vector<PickleValue> items(stack_.begin() + mark + 1, stack_.end());
    stack_.resize(mark);
    return items;
  }
  PickleList& list_top() {
    if (top().kind != PickleValue::Kind::kList) fail("append to a non-list");
    return *top().list;
  }
  PickleDict& dict_top() {
    if (top().kind != PickleValue::Kind::kDict) fail("setitem on a non-dict");
    return *top().dict;
  }
  void put(uint64_t idx) {
    if (idx > (1u << 28)) fail("memo index too large");
    if (memo_.size() <= idx) memo_.resize(idx + 1);
    memo_[idx] = top();
  }
  void get(uint64_t idx) {
    if (idx >= memo_.size()) fail(fmt::format("memo index {} not set", idx));
    push(memo_[idx]);
  }

  std::vector<uint8_t> b_;
  std::string what_;
  size_t pos_ = 0;
  std::vector<PickleValue> stack_;
  std::vector<PickleValue> memo_;
};

PickleValue unpickle(const std::string& path) {
  return Unpickler(read_file(path), path).run();
}

}  // namespace

int pos_index(const std::string& pos) {
  static const std::unordered_map<std::string, int> kEnum = {
      {"VERB", 0},     {"NOUN", 1},      {"DET", 2},      {"ADP", 3},     {"NUM", 4},
      {"AUX", 5},      {"PRON", 6},      {"ADJ", 7},      {"ADV", 8},     {"Loc_VIP", 9},
      {"Body_VIP", 10}, {"Obj_VIP", 11}, {"Act_VIP", 12}, {"Desc_VIP", 13}, {"OTHER", 14}};
  auto it = kEnum.find(pos);
  return it == kEnum.end() ? kPosOther : it->second;
}

std::string vip_category(const std::string& word) {
  for (const auto& [name, words] : vip_lists())
    if (std::find(words.begin(), words.end(), word) != words.end()) return name;
  return "";
}

WordVectors::WordVectors(FloatArray vectors, const std::vector<std::string>& words)
    : vectors_(std::move(vectors)) {
  if (vectors_.ndim() != 2)
    throw Error(fmt::format("word vectors: expected [N, D], got {}", shape_str(vectors_.shape)));
  if (static_cast<int64_t>(words.size()) != vectors_.dim(0))
    throw Error(fmt::format("word vectors: {} words for {} vectors", words.size(), vectors_.dim(0)));
  for (size_t i = 0; i < words.size(); ++i) index_.emplace(words[i], static_cast<int64_t>(i));
  if (!contains("unk")) throw Error("word vectors: no 'unk' entry");
}

WordVectors WordVectors::load(const std::string& dir, const std::string& prefix) {
  namespace fs = std::filesystem;
  const std::string data = (fs::path(dir) / (prefix + "_data.npy")).string();
  const std::string txt = (fs::path(dir) / (prefix + "_words.txt")).string();
  const std::string words_pkl = (fs::path(dir) / (prefix + "_words.pkl")).string();
  const std::string idx_pkl = (fs::path(dir) / (prefix + "_idx.pkl")).string();
  try {
    FloatArray vec = read_npy_f32(data);
    if (vec.ndim() != 2)
      throw Error(fmt::format("'{}': expected [N, D], got {}", data, shape_str(vec.shape)));
    if (fs::exists(txt)) {
      std::ifstream f(txt);
      std::vector<std::string> words;
      std::string line;
      while (std::getline(f, line)) {
        if (!line.empty() && line.back() == '\r') line.pop_back();
        words.push_back(line);
      }
      if (static_cast<int64_t>(words.size()) != vec.dim(0))
        throw Error(fmt::format("'{}': {} words for {} rows of '{}'", txt, words.size(),
                                vec.dim(0), data));
      return WordVectors(std::move(vec), words);
    }
    if (!fs::exists(words_pkl) || !fs::exists(idx_pkl))
      throw Error(fmt::format("no word list: expected '{}' or '{}' and '{}'", txt, words_pkl,
                              idx_pkl));
    const auto words = read_pickle_str_list(words_pkl);
    const auto idx = read_pickle_str_int_dict(idx_pkl);
    const int64_t d = vec.dim(1);
    FloatArray rows({static_cast<int64_t>(words.size()), d});
    for (size_t i = 0; i < words.size(); ++i) {
      auto it = idx.find(words[i]);
      if (it == idx.end())
        throw Error(fmt::format("'{}': word '{}' has no index in '{}'", words_pkl, words[i], idx_pkl));
      if (it->second < 0 || it->second >= vec.dim(0))
        throw Error(fmt::format("'{}': index {} of '{}' is outside the {} rows of '{}'", idx_pkl,
                                it->second, words[i], vec.dim(0), data));
      std::memcpy(rows.ptr() + i * d, vec.ptr() + it->second * d, sizeof(float) * d);
    }
    return WordVectors(std::move(rows), words);
  } catch (const std::exception& e) {
    rethrow_with_context(fmt::format("loading word vectors '{}/{}'", dir, prefix), e);
  }
}

const float* WordVectors::find(const std::string& word) const {
  auto it = index_.find(word);
  return it == index_.end() ? nullptr : vectors_.ptr() + it->second * dim();
}

void vectorize_token(const WordVectors& wv, const std::string& token, float* word_out,
                     float* pos_out) {
  const size_t slash = token.rfind('/');
  const std::string word = slash == std::string::npos ? token : token.substr(0, slash);
  const std::string pos = slash == std::string::npos ? "" : token.substr(slash + 1);
  std::fill(pos_out, pos_out + kPosDim, 0.0f);
  const float* v = wv.find(word);
  int p = kPosOther;
  if (v) {
    const std::string vip = vip_category(word);
    p = pos_index(vip.empty() ? pos : vip);
  } else {
    v = wv.find("unk");
  }
  std::copy(v, v + wv.dim(), word_out);
  pos_out[p] = 1.0f;
}

std::vector<std::string> wrap_tokens(const std::vector<std::string>& tokens,
                                     int64_t max_text_len) {
  if (max_text_len <= 0) throw Error(fmt::format("text_features: bad max_text_len {}", max_text_len));
  std::vector<std::string> t;
  t.push_back("sos/OTHER");
  const size_t n = std::min(tokens.size(), static_cast<size_t>(max_text_len));
  t.insert(t.end(), tokens.begin(), tokens.begin() + n);
  t.push_back("eos/OTHER");
  while (static_cast<int64_t>(t.size()) < max_text_len + 2) t.push_back("unk/OTHER");
  return t;
}

std::string token_word(const std::string& token) {
  const size_t slash = token.rfind('/');
  return slash == std::string::npos ? token : token.substr(0, slash);
}

TextFeatures text_features(const WordVectors& wv, const std::vector<std::string>& tokens,
                           int64_t max_text_len) {
  const auto t = wrap_tokens(tokens, max_text_len);
  TextFeatures out;
  out.sent_len = static_cast<int64_t>(std::min(tokens.size(), static_cast<size_t>(max_text_len)) + 2);
  const int64_t slots = max_text_len + 2, d = wv.dim();
  out.word_embs = FloatArray({slots, d});
  out.pos_ohot = FloatArray({slots, kPosDim});
  for (int64_t i = 0; i < slots; ++i)
    vectorize_token(wv, t[i], out.word_embs.ptr() + i * d, out.pos_ohot.ptr() + i * kPosDim);
  return out;
}

std::vector<std::string> read_pickle_str_list(const std::string& path) {
  const auto v = unpickle(path);
  if (v.kind != PickleValue::Kind::kList)
    throw Error(fmt::format("'{}': expected a pickled list of str", path));
  std::vector<std::string> out;
  for (const auto& x : *v.list) {
    if (x.kind != PickleValue::Kind::kStr)
      throw Error(fmt::format("'{}': list item {} is not a str", path, out.size()));
    out.push_back(x.s);
  }
  return out;
}

std::unordered_map<std::string, int64_t> read_pickle_str_int_dict(const std::string& path) {
  const auto v = unpickle(path);
  if (v.kind != PickleValue::Kind::kDict)
    throw Error(fmt::format("'{}': expected a pickled dict of str to int", path));
  std::unordered_map<std::string, int64_t> out;
  for (const auto& [k, x] : *v.dict) {
    if (k.kind != PickleValue::Kind::kStr || x.kind != PickleValue::Kind::kInt)
      throw Error(fmt::format("'{}': dict entry {} is not str -> int", path, out.size()));
    out[k.s] = x.i;
  }
  return out;
}

}  // namespace motion

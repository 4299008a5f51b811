#include "motion/text/word_vectorizer.h"

#include <fmt/format.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <unordered_map>
#include <utility>

#include "motion/core/error.h"
#include "motion/io/file.h"
#include "motion/io/npy.h"
#include "motion/io/pickle.h"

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

// The GloVe pickles hold only lists of str and dicts of str -> int: no global is allowed.
class WordListHooks : public PickleHooks {
 public:
  std::string refusal_hint() const override {
    return "only str, int, list and dict are accepted";
  }
};

PickleTree unpickle_file(const std::string& path) {
  WordListHooks hooks;
  return unpickle(read_file(path), "'" + path + "': pickle", &hooks);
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
  const auto tree = unpickle_file(path);
  const PickleValue& v = tree.root();
  if (!v.is(PickleValue::Kind::kList))
    throw Error(fmt::format("'{}': expected a pickled list of str", path));
  std::vector<std::string> out;
  for (const PickleValue* x : v.items) {
    if (!x->is(PickleValue::Kind::kStr))
      throw Error(fmt::format("'{}': list item {} is not a str", path, out.size()));
    out.push_back(x->s);
  }
  return out;
}

std::unordered_map<std::string, int64_t> read_pickle_str_int_dict(const std::string& path) {
  const auto tree = unpickle_file(path);
  const PickleValue& v = tree.root();
  if (!v.is(PickleValue::Kind::kDict))
    throw Error(fmt::format("'{}': expected a pickled dict of str to int", path));
  std::unordered_map<std::string, int64_t> out;
  for (const auto& [k, x] : v.dict) {
    // Python's True/False are ints too (NEWTRUE/NEWFALSE).
    const bool is_int = x->is(PickleValue::Kind::kInt) || x->is(PickleValue::Kind::kBool);
    if (!k->is(PickleValue::Kind::kStr) || !is_int)
      throw Error(fmt::format("'{}': dict entry {} is not str -> int", path, out.size()));
    out[k->s] = x->i;
  }
  return out;
}

}  // namespace motion

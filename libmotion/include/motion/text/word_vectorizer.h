// The text side of the T2M evaluator (spec bipo-model.md section 7.1): caption "word/POS" tokens
// -> sos/eos-wrapped, unk-padded word vectors [22, 300] and 15-way POS/VIP one-hots [22, 15].
// Port of utils/word_vectorizer.py (POS_enumerator, the VIP word lists, WordVectorizer) and of
// the eval dataset's token wrapping.
//
// Word vectors are supplied by the user: the official GloVe extract of the T2M evaluator
// (glove/our_vab_data.npy, our_vab_words.pkl, our_vab_idx.pkl) or the same content as
// <prefix>_data.npy + <prefix>_words.txt (one word per line; line i is row i). See
// docs/evaluator.md.
#pragma once

#include <cstdint>
#include <string>
#include <unordered_map>
#include <vector>

#include "motion/core/array.h"

namespace motion {

constexpr int kPosDim = 15;
constexpr int kPosOther = 14;

// POS_enumerator: VERB 0, NOUN 1, DET 2, ADP 3, NUM 4, AUX 5, PRON 6, ADJ 7, ADV 8, Loc_VIP 9,
// Body_VIP 10, Obj_VIP 11, Act_VIP 12, Desc_VIP 13, OTHER 14. Unknown names give OTHER.
int pos_index(const std::string& pos);
// The VIP category of a word ("Loc_VIP", ...) or "" when the word is in no VIP list.
std::string vip_category(const std::string& word);

class WordVectors {
 public:
  WordVectors() = default;
  // vectors [N, D]; words[i] names row i. Must contain "unk" (plus "sos" and "eos" for captions).
  WordVectors(FloatArray vectors, const std::vector<std::string>& words);
  // Loads <dir>/<prefix>_data.npy with either <prefix>_words.txt, or the official pickles
  // <prefix>_words.pkl + <prefix>_idx.pkl (word2vec[w] = data[idx[w]] for w in words, as
  // WordVectorizer does). Throws motion::Error naming the file.
  static WordVectors load(const std::string& dir, const std::string& prefix = "our_vab");

  int64_t dim() const { return vectors_.ndim() == 2 ? vectors_.dim(1) : 0; }
  int64_t size() const { return static_cast<int64_t>(index_.size()); }
  bool contains(const std::string& word) const { return index_.count(word) != 0; }
  // The vector of `word`, or nullptr when absent.
  const float* find(const std::string& word) const;

 private:
  FloatArray vectors_;
  std::unordered_map<std::string, int64_t> index_;
};

// One caption's evaluator input.
struct TextFeatures {
  FloatArray word_embs;  // [max_text_len + 2, D]
  FloatArray pos_ohot;   // [max_text_len + 2, 15]
  int64_t sent_len = 0;  // sos + words + eos, <= max_text_len + 2
};

// WordVectorizer.__getitem__ for one "word/POS" token: a known word takes its vector and its VIP
// category if it has one, else its POS (OTHER when not enumerated); an unknown word takes the
// "unk" vector and OTHER. The POS is the text after the last '/'; a token without '/' has POS "".
void vectorize_token(const WordVectors& wv, const std::string& token, float* word_out,
                     float* pos_out);
// The eval dataset's wrapping of "word/POS" tokens: cut to max_text_len, then sos/OTHER +
// tokens + eos/OTHER, then unk/OTHER padding to max_text_len + 2 slots.
std::vector<std::string> wrap_tokens(const std::vector<std::string>& tokens,
                                     int64_t max_text_len = 20);
// The word of a "word/POS" token (the text before the last '/').
std::string token_word(const std::string& token);
// The eval dataset's wrapping (wrap_tokens), vectorized: tokens cut to max_text_len, then sos/OTHER + tokens + eos/OTHER,
// then unk/OTHER padding to max_text_len + 2 slots.
TextFeatures text_features(const WordVectors& wv, const std::vector<std::string>& tokens,
                           int64_t max_text_len = 20);

// The GloVe side files, read by the restricted unpickler of motion/io/pickle.h with no global
// allowed (nothing is imported, called or built). Throws motion::Error naming the file and the
// byte offset on a refused global or a malformed pickle, and naming the file when the content
// is not a list of str / a dict of str -> int.
std::vector<std::string> read_pickle_str_list(const std::string& path);
std::unordered_map<std::string, int64_t> read_pickle_str_int_dict(const std::string& path);

}  // namespace motion

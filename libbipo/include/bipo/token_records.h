// Record-level tokenization: feature or joint records in, token records out, and back. This is
// what motion-tokenize and motion-detokenize (and the Python module) call over bipo::Tokenizer.
// Records are buffered and encoded `batch` at a time; they come out in input order.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "bipo/tokenizer.h"
#include "motion/core/record.h"

namespace bipo {

// The unnormalized features [T, D] of a feature or joint record (joints become their features),
// checked for `tok`: T >= frames per token and D its feature dim. Throws bipo::Error (without
// the record's place) on normalized features, another kind or a bad shape.
motion::FloatArray tokenizer_input(const Tokenizer& tok, const motion::Record& r);

// Feature/joint records -> token records (Tokenizer::token_record: name, fps, captions and meta
// kept; meta "tokenizer" and "n_frames").
class RecordTokenizer {
 public:
  RecordTokenizer(const Tokenizer& tok, int batch = 64);
  // `what` names the record in errors ("<what>: expected features ...").
  std::vector<motion::Record> add(motion::Record r, const std::string& what);
  std::vector<motion::Record> finish();
  double busy_seconds() const { return busy_s_; }  // time spent in the model

 private:
  const Tokenizer& tok_;
  int batch_;
  std::vector<motion::Record> recs_;
  std::vector<motion::FloatArray> feats_;
  double busy_s_ = 0;
};

// Token records of `tok` -> unnormalized feature records (name, fps, captions and meta kept,
// without "n_frames").
class RecordDetokenizer {
 public:
  RecordDetokenizer(const Tokenizer& tok, int batch = 64);
  std::vector<motion::Record> add(motion::Record r, const std::string& what);
  std::vector<motion::Record> finish();

 private:
  const Tokenizer& tok_;
  int batch_;
  std::vector<motion::Record> recs_;
  std::vector<motion::Array<int32_t>> codes_;
};

// Codebook usage of token arrays [n_parts, L]: per part the distinct codes used and the
// perplexity exp(H) of the code histogram.
class CodeUsage {
 public:
  explicit CodeUsage(const VQConfig& cfg);
  void add(const motion::Array<int32_t>& tokens);
  int n_parts() const { return static_cast<int>(counts_.size()); }
  int64_t used(int part) const;
  double perplexity(int part) const;

 private:
  std::vector<std::vector<int64_t>> counts_;  // per part: uses of each code
};

}  // namespace bipo

// CLIP's byte-level BPE tokenizer (openai/CLIP simple_tokenizer.py + clip.tokenize), without
// Python: UTF-8 caption in, the ids CLIP ViT-B/32 was trained on out.
//
// Pipeline (each stage is exposed for tests and debugging):
//   1. clip_fix_text: the ftfy.fix_text (6.3.1, default settings) steps that matter for
//      captions: HTML entities (only when the text has no '<'), mojibake (UTF-8 read as
//      Latin-1 / Windows-1252), C1 controls, Latin ligatures, full-width forms, curly quotes,
//      line breaks, terminal escapes, control characters, NFC; repeated until nothing changes.
//   2. clip_clean_text: html.unescape twice, strip, collapse \s+ to one space (Python's
//      str.isspace set, unicode spaces included), Python str.lower (İ -> i + U+0307, final Σ -> ς).
//   3. clip_pre_tokenize: CLIP's regex `pat` (<|startoftext|>, <|endoftext|>, 's 't 're 've 'm
//      'll 'd, \p{L}+, \p{N}, [^\s\p{L}\p{N}]+).
//   4. ClipTokenizer::encode: bytes -> bytes_to_unicode alphabet -> BPE merges -> ids.
//   5. ClipTokenizer::tokenize: [SOT] + ids + [EOT], truncated and zero-padded to 77.
// Unicode tables come from ICU (NFC, lowercase, general categories).
//
// Known deviation from ftfy: mojibake repair handles UTF-8 that was decoded as Latin-1 or
// Windows-1252 (the common case), not ftfy's other single-byte encodings, its badness
// heuristics for partly garbled text, or restore_byte_a0 (mojibake whose 0xA0 byte became a
// space). All 250 reference fixture lines match exactly.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace motion {

// Stage 1. `text` must be valid UTF-8 (else motion::Error giving the byte offset).
std::string clip_fix_text(const std::string& text);
// Stages 1 + 2: exactly the string CLIP's regex sees.
std::string clip_clean_text(const std::string& text);
// Stage 3 on an already cleaned string: the pieces, in order.
std::vector<std::string> clip_pre_tokenize(const std::string& cleaned);
// Python's html.unescape (HTML5 named references with the longest-prefix rule for names
// without ';', numeric references with the HTML5 replacement table).
std::string html_unescape(const std::string& text);

class ClipTokenizer {
 public:
  static constexpr int kSot = 49406;  // <|startoftext|>
  static constexpr int kEot = 49407;  // <|endoftext|>
  static constexpr int kVocabSize = 49408;
  static constexpr int kContextLength = 77;

  // Reads the gzipped merge list (bpe_simple_vocab_16e6.txt.gz). Throws motion::Error naming
  // the file when it is missing, not gzip, or has fewer merges than CLIP uses (48894).
  explicit ClipTokenizer(const std::string& merges_path);
  ~ClipTokenizer();
  ClipTokenizer(const ClipTokenizer&) = delete;
  ClipTokenizer& operator=(const ClipTokenizer&) = delete;

  // SimpleTokenizer.encode: the raw BPE ids, no SOT/EOT. Thread-safe (the BPE cache is locked).
  std::vector<int> encode(const std::string& text) const;
  // clip.tokenize(text, context_length, truncate): [context_length] ids, SOT first, EOT after
  // the content, zeros after that. Longer inputs keep the first context_length ids and end in
  // EOT when `truncate`; without it they throw motion::Error quoting the text.
  std::vector<int64_t> tokenize(const std::string& text, int context_length = kContextLength,
                                bool truncate = true) const;
  // [n, context_length] row-major.
  std::vector<int64_t> tokenize(const std::vector<std::string>& texts,
                                int context_length = kContextLength, bool truncate = true) const;

  // The vocabulary string of an id (bytes_to_unicode alphabet, "</w>" ends a word).
  const std::string& token_string(int id) const;
  // SimpleTokenizer.decode: ids back to text ("</w>" becomes a space). SOT/EOT decode to their
  // token strings; padding zeros decode to "!".
  std::string decode(const std::vector<int>& ids) const;
  int vocab_size() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace motion

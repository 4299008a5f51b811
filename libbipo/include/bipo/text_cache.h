// On-disk cache of caption embeddings, so that a dataset's captions are encoded once per text
// encoder and training / evaluation never re-encode them.
//
// File layout (little-endian), version 1:
//   "BIPOTXTC" (8 bytes) | u32 version | u32 dim | u32 n_hash | hash bytes (the encoder's
//   hash()) | u64 n_entries | n_entries x { u32 n_text | UTF-8 text | dim x f32 }
// Entries are unique by text; a file holds one encoder's vectors (keyed by its hash).
#pragma once

#include <torch/torch.h>

#include <string>
#include <unordered_map>
#include <vector>

#include "bipo/text_encoder.h"

namespace bipo {

class TextCache {
 public:
  static constexpr uint32_t kVersion = 1;

  TextCache(std::string encoder_hash, int dim);
  // Reads a cache file. Throws bipo::Error naming the file on a bad magic, "Unsupported text
  // cache version N.", or a truncated file.
  static TextCache load(const std::string& path);
  // Writes atomically (temporary file + rename).
  void save(const std::string& path) const;

  const std::string& encoder_hash() const { return hash_; }
  int dim() const { return dim_; }
  size_t size() const { return index_.size(); }
  // The cached vector of `text` ([dim] floats), or nullptr.
  const float* find(const std::string& text) const;
  // Adds or replaces. `v` holds dim() floats.
  void put(const std::string& text, const float* v);

 private:
  std::string hash_;
  int dim_;
  std::vector<std::string> texts_;
  std::vector<float> values_;  // [size(), dim]
  std::unordered_map<std::string, size_t> index_;
};

// The cache file for `encoder` in `dir`: dir/text_cache_<hash>.bin (hash made file-name safe).
std::string text_cache_path(const std::string& dir, const TextEncoder& encoder);

// [N] texts -> [N, dim] float32 CPU, reading `path` when it exists (it must belong to
// encoder.hash(), else bipo::Error naming both hashes), encoding only the texts it lacks, in
// batches of `batch_size`, and rewriting `path` when anything was added. `n_encoded`, when not
// null, receives how many distinct texts had to be encoded.
torch::Tensor encode_cached(TextEncoder& encoder, const std::vector<std::string>& texts,
                            const std::string& path, int batch_size = 64,
                            size_t* n_encoded = nullptr);

}  // namespace bipo

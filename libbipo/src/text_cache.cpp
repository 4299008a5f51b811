#include "bipo/text_cache.h"

#include <cstring>
#include <filesystem>
#include <unordered_set>

#include "bipo/error.h"
#include "motion/io/file.h"

namespace bipo {
namespace {

constexpr char kMagic[8] = {'B', 'I', 'P', 'O', 'T', 'X', 'T', 'C'};

template <typename T>
void put_le(std::string& out, T v) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));  // the project targets little-endian hosts
  out.append(b, sizeof(T));
}

struct Reader {
  const std::vector<uint8_t>& data;
  size_t pos = 0;
  const std::string& path;
  void need(size_t n) const {
    if (pos + n > data.size())
      throw Error("text cache '" + path + "' is truncated: needs " + std::to_string(pos + n) +
                  " bytes, has " + std::to_string(data.size()));
  }
  template <typename T>
  T get() {
    need(sizeof(T));
    T v;
    std::memcpy(&v, data.data() + pos, sizeof(T));
    pos += sizeof(T);
    return v;
  }
  std::string bytes(size_t n) {
    need(n);
    std::string s(reinterpret_cast<const char*>(data.data() + pos), n);
    pos += n;
    return s;
  }
};

}  // namespace

TextCache::TextCache(std::string encoder_hash, int dim)
    : hash_(std::move(encoder_hash)), dim_(dim) {
  if (dim <= 0) throw Error("text cache: dim must be positive, got " + std::to_string(dim));
}

TextCache TextCache::load(const std::string& path) {
  const auto data = motion::read_file(path);
  Reader r{data, 0, path};
  if (data.size() < 8 || std::memcmp(data.data(), kMagic, 8) != 0)
    throw Error("'" + path + "' is not a text cache (no BIPOTXTC magic)");
  r.pos = 8;
  const auto version = r.get<uint32_t>();
  if (version != kVersion)
    throw Error("'" + path + "': Unsupported text cache version " + std::to_string(version) + ".");
  const auto dim = r.get<uint32_t>();
  const auto n_hash = r.get<uint32_t>();
  TextCache cache(r.bytes(n_hash), static_cast<int>(dim));
  const auto n = r.get<uint64_t>();
  std::vector<float> v(dim);
  for (uint64_t i = 0; i < n; ++i) {
    const auto n_text = r.get<uint32_t>();
    const std::string text = r.bytes(n_text);
    r.need(dim * sizeof(float));
    std::memcpy(v.data(), data.data() + r.pos, dim * sizeof(float));
    r.pos += dim * sizeof(float);
    cache.put(text, v.data());
  }
  if (r.pos != data.size())
    throw Error("text cache '" + path + "' has " + std::to_string(data.size() - r.pos) +
                " trailing bytes");
  return cache;
}

void TextCache::save(const std::string& path) const {
  std::string out(kMagic, 8);
  put_le<uint32_t>(out, kVersion);
  put_le<uint32_t>(out, static_cast<uint32_t>(dim_));
  put_le<uint32_t>(out, static_cast<uint32_t>(hash_.size()));
  out += hash_;
  put_le<uint64_t>(out, texts_.size());
  for (size_t i = 0; i < texts_.size(); ++i) {
    put_le<uint32_t>(out, static_cast<uint32_t>(texts_[i].size()));
    out += texts_[i];
    out.append(reinterpret_cast<const char*>(values_.data() + i * dim_), dim_ * sizeof(float));
  }
  motion::write_file_atomic(path, out.data(), out.size());
}

const float* TextCache::find(const std::string& text) const {
  const auto it = index_.find(text);
  return it == index_.end() ? nullptr : values_.data() + it->second * dim_;
}

void TextCache::put(const std::string& text, const float* v) {
  const auto it = index_.find(text);
  if (it != index_.end()) {
    std::copy(v, v + dim_, values_.begin() + static_cast<std::ptrdiff_t>(it->second * dim_));
    return;
  }
  index_.emplace(text, texts_.size());
  texts_.push_back(text);
  values_.insert(values_.end(), v, v + dim_);
}

std::string text_cache_path(const std::string& dir, const TextEncoder& encoder) {
  std::string h = encoder.hash();
  for (char& c : h)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-' && c != '_') c = '_';
  return (std::filesystem::path(dir) / ("text_cache_" + h + ".bin")).string();
}

torch::Tensor encode_cached(TextEncoder& encoder, const std::vector<std::string>& texts,
                            const std::string& path, int batch_size, size_t* n_encoded) {
  if (batch_size <= 0)
    throw Error("encode_cached: batch_size must be positive, got " + std::to_string(batch_size));
  const int dim = encoder.dim();
  TextCache cache(encoder.hash(), dim);
  if (std::filesystem::exists(path)) {
    cache = TextCache::load(path);
    if (cache.encoder_hash() != encoder.hash())
      throw Error("text cache '" + path + "' belongs to encoder " + cache.encoder_hash() +
                  ", not " + encoder.hash());
    if (cache.dim() != dim)
      throw Error("text cache '" + path + "' holds " + std::to_string(cache.dim()) +
                  "-dim vectors, encoder gives " + std::to_string(dim));
  }
  std::vector<std::string> missing;
  std::unordered_set<std::string> seen;
  for (const auto& t : texts)
    if (!cache.find(t) && seen.insert(t).second) missing.push_back(t);
  for (size_t b = 0; b < missing.size(); b += static_cast<size_t>(batch_size)) {
    const std::vector<std::string> batch(
        missing.begin() + static_cast<std::ptrdiff_t>(b),
        missing.begin() + static_cast<std::ptrdiff_t>(std::min(missing.size(), b + batch_size)));
    const auto emb = encoder.encode(batch).to(torch::kFloat).contiguous();  // [n, dim]
    if (emb.dim() != 2 || emb.size(0) != static_cast<int64_t>(batch.size()) || emb.size(1) != dim)
      throw Error("text encoder " + encoder.name() + " returned shape " +
                  std::to_string(emb.size(0)) + "x" +
                  std::to_string(emb.dim() > 1 ? emb.size(1) : 0) + " for " +
                  std::to_string(batch.size()) + " texts");
    for (size_t i = 0; i < batch.size(); ++i)
      cache.put(batch[i], emb[static_cast<int64_t>(i)].data_ptr<float>());
  }
  if (!missing.empty()) cache.save(path);
  if (n_encoded) *n_encoded = missing.size();
  auto out = torch::empty({static_cast<int64_t>(texts.size()), dim});
  for (size_t i = 0; i < texts.size(); ++i)
    std::memcpy(out[static_cast<int64_t>(i)].data_ptr<float>(), cache.find(texts[i]),
                dim * sizeof(float));
  return out;
}

}  // namespace bipo

#include "bipo/token_records.h"

#include <fmt/format.h>

#include <chrono>
#include <cmath>

#include "bipo/error.h"
#include "motion/core/features.h"

namespace bipo {

motion::FloatArray tokenizer_input(const Tokenizer& tok, const motion::Record& r) {
  motion::FloatArray f;
  if (r.kind == motion::RecordKind::kJoints) {
    f = motion::extract_features(r.floats());
  } else if (r.kind == motion::RecordKind::kFeatures) {
    if (r.meta.value("normalized", false)) throw Error("features are normalized; give unnormalized features");
    f = r.floats();
  } else {
    throw Error(fmt::format("expected features or joints, got {}", motion::record_kind_name(r.kind)));
  }
  if (f.ndim() != 2 || f.dim(1) != tok.normalizer().dim() || f.dim(0) < tok.frames_per_token())
    throw Error(fmt::format("expected features [T >= {}, {}], got {}", tok.frames_per_token(), tok.normalizer().dim(),
                            motion::shape_str(f.shape)));
  return f;
}

RecordTokenizer::RecordTokenizer(const Tokenizer& tok, int batch) : tok_(tok), batch_(batch) {
  if (batch < 1) throw Error(fmt::format("tokenize: batch {} is not >= 1", batch));
}

std::vector<motion::Record> RecordTokenizer::add(motion::Record r, const std::string& what) {
  try {
    feats_.push_back(tokenizer_input(tok_, r));
  } catch (const std::exception& e) {
    throw Error(fmt::format("{}: {}", what, e.what()));
  }
  recs_.push_back(std::move(r));
  if (static_cast<int>(recs_.size()) >= batch_) return finish();
  return {};
}

std::vector<motion::Record> RecordTokenizer::finish() {
  std::vector<motion::Record> out;
  if (recs_.empty()) return out;
  const auto t0 = std::chrono::steady_clock::now();
  const auto codes = tok_.tokenize(feats_, batch_);
  busy_s_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  for (size_t i = 0; i < recs_.size(); ++i) out.push_back(tok_.token_record(recs_[i], codes[i], feats_[i].dim(0)));
  recs_.clear();
  feats_.clear();
  return out;
}

RecordDetokenizer::RecordDetokenizer(const Tokenizer& tok, int batch) : tok_(tok), batch_(batch) {
  if (batch < 1) throw Error(fmt::format("detokenize: batch {} is not >= 1", batch));
}

std::vector<motion::Record> RecordDetokenizer::add(motion::Record r, const std::string& what) {
  tok_.check_token_record(r, what);
  codes_.push_back(r.ints());
  recs_.push_back(std::move(r));
  if (static_cast<int>(recs_.size()) >= batch_) return finish();
  return {};
}

std::vector<motion::Record> RecordDetokenizer::finish() {
  std::vector<motion::Record> out;
  if (recs_.empty()) return out;
  const auto feats = tok_.detokenize(codes_, batch_);
  for (size_t i = 0; i < recs_.size(); ++i) {
    motion::Record rec = motion::Record::features(recs_[i].name, feats[i]);
    rec.fps = recs_[i].fps;
    rec.captions = recs_[i].captions;
    rec.meta = recs_[i].meta;
    rec.meta.erase("n_frames");
    out.push_back(std::move(rec));
  }
  recs_.clear();
  codes_.clear();
  return out;
}

CodeUsage::CodeUsage(const VQConfig& cfg) : counts_(cfg.parts.size()) {
  for (size_t p = 0; p < cfg.parts.size(); ++p) counts_[p].assign(cfg.parts[p].n_codes, 0);
}

void CodeUsage::add(const motion::Array<int32_t>& c) {
  if (c.ndim() != 2 || c.dim(0) != n_parts())
    throw Error(fmt::format("code usage: expected tokens [{}, L], got {}", n_parts(), motion::shape_str(c.shape)));
  for (int p = 0; p < n_parts(); ++p) {
    auto& k = counts_[p];
    for (int64_t l = 0; l < c.dim(1); ++l) {
      const int32_t id = c.data[p * c.dim(1) + l];
      if (id < 0) throw Error(fmt::format("code usage: negative code {}", id));
      if (id >= static_cast<int32_t>(k.size())) k.resize(id + 1, 0);
      ++k[id];
    }
  }
}

int64_t CodeUsage::used(int part) const {
  int64_t n = 0;
  for (auto v : counts_.at(part)) n += v > 0;
  return n;
}

double CodeUsage::perplexity(int part) const {
  int64_t total = 0;
  for (auto v : counts_.at(part)) total += v;
  double h = 0;
  for (auto v : counts_.at(part))
    if (v > 0) h -= (double(v) / total) * std::log(double(v) / total);
  return std::exp(h);
}

}  // namespace bipo

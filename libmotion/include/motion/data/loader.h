// The training data loader: random windows of normalized features from a dataset folder, with
// a random caption per sample, optional runtime mirroring and background prefetch. Seeded and
// deterministic: the same options give the same batches, whatever the prefetch depth.
//
// Sampling follows the reference loaders (ParCo/BiPO dataset_VQ_bodypart.py for kFixed,
// dataset_tokenize_bodypart.py / dataset_TM_eval_bodypart.py for kVariable): clips are loaded
// once, each epoch visits every item once in a seeded shuffled order, and the last incomplete
// batch of an epoch is dropped (drop_last).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "motion/core/array.h"
#include "motion/data/normalize.h"

namespace motion {

struct LoaderOptions {
  std::string source;             // dataset folder (HumanML3D layout) or .h5 pack (motion/h5pack.h)
  std::string split = "train";    // split file name: train, val, test, train_val, all
  int batch_size = 32;
  // Window sampling.
  //  kFixed: windows of exactly `window` frames at a uniform random start (VQ-VAE, 64); clips
  //    shorter than `window` are skipped.
  //  kVariable: each item is a whole clip, or the rows [int(start*fps), int(end*fps)) of a
  //    caption with a time span; items with fewer than `min_frames` (40) or at least
  //    `max_clip_frames` (200) rows are skipped. A sample's length is the item's length rounded
  //    down to a multiple of `unit` (4), one unit shorter with probability 1/3 when unit < 10,
  //    cropped at a uniform random start, zero padded to `max_frames` (196).
  enum class Mode { kFixed, kVariable } mode = Mode::kFixed;
  int window = 64;
  int max_frames = 196;
  int min_frames = 40;
  int max_clip_frames = 200;
  int unit = 4;
  bool mirror = false;            // mirror half of the samples at run time (caption too)
  bool normalize = true;          // apply `normalizer` (required when true)
  Normalizer normalizer;
  uint64_t seed = 0;
  int prefetch = 2;               // batches prepared ahead on a background thread; 0 = inline
  void validate() const;          // throws motion::Error naming the bad field
};

struct Batch {
  FloatArray features;                // [B, T_max, D] normalized, zero padded after lengths[b]
  std::vector<int64_t> lengths;       // [B] valid frames
  std::vector<std::string> captions;  // [B] one caption each ("" when the clip has none)
  std::vector<std::vector<std::string>> tokens;  // [B] its "word/POS" tokens
  std::vector<std::string> names;     // [B] clip ids ("M" prefix when mirrored at run time)
  int64_t epoch = 0;                  // epoch the batch belongs to
};

class Loader {
 public:
  // Loads every clip of the split into memory. Throws motion::Error when the source cannot be
  // read, a clip has the wrong feature dim, or fewer items than batch_size pass the filter.
  explicit Loader(LoaderOptions opt);
  ~Loader();
  Loader(const Loader&) = delete;
  Loader& operator=(const Loader&) = delete;

  Batch next();                 // never ends: epochs reshuffle with the seeded generator
  int64_t n_clips() const;      // clips that pass the length filter
  int64_t n_items() const;      // sampling items (clips, plus caption sub-segments in kVariable)
  int64_t n_skipped() const;    // clips of the split skipped by the length filter
  int feature_dim() const;
  int64_t epoch() const;        // epoch of the last batch returned by next()
  int64_t batches_per_epoch() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace motion

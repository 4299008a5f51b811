// The training data loader: random windows of normalized features from a dataset folder or an
// HDF5 pack, with a random caption per sample, optional runtime mirroring and background
// prefetch. Seeded and deterministic: the same seed gives the same batches.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "motion/array.h"
#include "motion/normalize.h"

namespace motion {

struct LoaderOptions {
  std::string source;             // dataset folder or .h5 pack
  std::string split = "train";
  int batch_size = 32;
  // Window sampling. kFixed: windows of exactly `window` frames (VQ-VAE, 64); clips shorter
  // than `window` are skipped. kVariable: the whole clip cropped to at most `max_frames` (196)
  // frames, length rounded down to a multiple of `unit` (4), clips with fewer than
  // `min_frames` (40) frames skipped, as the reference's transformer loader.
  enum class Mode { kFixed, kVariable } mode = Mode::kFixed;
  int window = 64;
  int max_frames = 196;
  int min_frames = 40;
  int unit = 4;
  bool mirror = false;            // mirror half of the samples at run time (caption too)
  bool normalize = true;          // apply `normalizer` (required when true)
  Normalizer normalizer;
  uint64_t seed = 0;
  int prefetch = 2;               // batches prepared ahead on a background thread
  void validate() const;
};

struct Batch {
  FloatArray features;                // [B, T_max, D] normalized, zero padded
  std::vector<int64_t> lengths;       // [B] valid frames
  std::vector<std::string> captions;  // [B] one caption each
  std::vector<std::string> names;     // [B] clip ids ("M" prefix when mirrored at run time)
};

class Loader {
 public:
  explicit Loader(LoaderOptions opt);
  ~Loader();
  Batch next();                 // never ends: epochs reshuffle with the seeded generator
  int64_t n_clips() const;      // clips that pass the length filter
  int64_t epoch() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace motion

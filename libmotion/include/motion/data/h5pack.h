// An HDF5 pack of a whole HumanML3D-layout dataset: every clip's features concatenated in one
// [R, D] float32 dataset plus offsets, so that a training loop reads the dataset in one call.
//
// File layout (version 2; a string attribute "magic" = "bipo-motion dataset pack" and an int
// attribute "version" on the root group):
//   /features         float32 [R, D]   clip i is rows offsets[i] .. offsets[i+1]
//   /offsets          int64   [n + 1]
//   /lengths          int64   [n]      offsets[i+1] - offsets[i]
//   /names            strings [n]      clip ids
//   /split            strings [n]      "train", "val", "test" or "" (from the split files)
//   /caption_offsets  int64   [n + 1]  clip i's captions are caption_offsets[i] .. [i+1]
//   /captions         strings [m]      texts/ lines, "caption#tokens#start#end"
//   /mean, /std       float32 [D]      only when the dataset has Mean.npy and Std.npy
// Root attributes also hold "fps" (double), "feature_dim" (int) and "source" (string).
// Datasets are stored contiguously (the reader refuses chunked ones, so that no compression can
// turn a small corrupt file into a large allocation).
// A list of strings is one uint8 dataset: the UTF-8 bytes of each string followed by a NUL byte.
// String attributes are fixed-length, NUL-padded strings. No part of a version 2 pack is an HDF5
// variable-length string: reading those goes through libhdf5's global heap, which libhdf5 1.10
// does not check on corrupt files (fuzz/README.md).
//
// Version 1 (still read) had the same datasets, but its string lists and string attributes were
// variable-length strings. The reader reads a variable-length string only in a version 1 pack, so
// a version 1 pack from an untrusted source is only as safe as libhdf5; rewrite it with
// motion-pack.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "motion/core/array.h"
#include "motion/data/dataset.h"

namespace motion {

constexpr int kPackVersion = 2;

struct DatasetPack {
  std::string source;                          // the dataset folder it was packed from
  double fps = 20.0;
  FloatArray features;                         // [R, D] every clip, concatenated
  std::vector<int64_t> offsets;                // [n + 1]
  std::vector<std::string> names;              // [n]
  std::vector<std::string> splits;             // [n] "train", "val", "test" or ""
  std::vector<std::vector<Caption>> captions;  // [n]
  FloatArray mean, std;                        // [D], or empty

  int64_t n_clips() const { return static_cast<int64_t>(names.size()); }
  int feature_dim() const { return features.ndim() == 2 ? static_cast<int>(features.dim(1)) : 0; }
  int64_t length(int64_t i) const { return offsets.at(i + 1) - offsets.at(i); }
  FloatArray clip(int64_t i) const;  // [length(i), D] copy
  // Indices of the clips of a split: train, val, test, train_val or all.
  std::vector<int64_t> split_indices(const std::string& split) const;
};

// Packs the clips of `split` ("all" by default) of a dataset folder into `path`, atomically.
// Throws motion::Error naming the clip on a bad feature file (wrong dim, NaN).
void write_pack(const Dataset& ds, const std::string& path, const std::string& split = "all");
// Reads a pack. Throws motion::Error("'<path>': Unsupported dataset pack version N.") on a
// version it does not know and names the path and the dataset on any other problem.
DatasetPack read_pack(const std::string& path);

}  // namespace motion

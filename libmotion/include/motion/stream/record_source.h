// Record sources and sinks: every input an app accepts (.npy, record streams, dataset folders,
// stdin) as a sequence of records, and every output (.npy, stream file, stdout).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include "motion/core/record.h"

namespace motion {

// Opens any input an app accepts and yields records: a .npy file (kind from shape: [T, J, 3]
// joints, [T, D] features), a HumanML3D-layout dataset folder (features of every clip of
// the split, with captions), a record-stream file, or "-" (stdin: stream or .npy image).
// A .npy inside a dataset's new_joint_vecs/ or new_joints/ picks up captions from ../texts/.
// Errors name the source (and the record index and name for streams).
class RecordSource {
 public:
  // `dataset_kind` picks what a dataset folder yields: kFeatures (new_joint_vecs/) or kJoints
  // (new_joints/).
  explicit RecordSource(const std::string& path, const std::string& split = "all",
                        RecordKind dataset_kind = RecordKind::kFeatures);
  ~RecordSource();
  std::optional<Record> next();
  const std::string& what() const { return what_; }
  // Records this source will yield when known up front (.npy: 1, dataset: its ids), else -1.
  int64_t n_known() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::string what_;
};

// Writes records to "-" (stdout stream), a stream file, or a .npy (exactly one record) chosen by
// the extension. File outputs are atomic: nothing is left at `path` unless close() succeeds.
class RecordSink {
 public:
  explicit RecordSink(const std::string& path);
  ~RecordSink();
  void write(const Record& r);
  void close();  // commits the file; throws on error (a .npy output with no record included)
  int64_t n_written() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Sharding a batch job over processes: shard `index` of `count` takes the contiguous block
// shard_range(total, index, count) of the input's records, in order, so that the shards'
// outputs concatenated in shard order are the single-process output.
struct ShardSpec {
  int index = 0, count = 1;
};
// "I/N" with 0 <= I < N; throws motion::Error quoting the text.
ShardSpec parse_shard(const std::string& text);
// [begin, end): consecutive blocks in order, the first total % count one record larger.
std::pair<int64_t, int64_t> shard_range(int64_t total, int index, int count);
// How many records `path` holds: known up front for .npy files and dataset folders, else one
// counting pass over the stream file. Throws motion::Error for stdin ("-"), which cannot be
// read twice.
int64_t count_records(const std::string& path, const std::string& split = "all",
                      RecordKind dataset_kind = RecordKind::kFeatures);

}  // namespace motion

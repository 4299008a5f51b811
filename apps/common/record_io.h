// Record I/O for the apps: open inputs and outputs, walk records with error context and a
// progress bar, and check what a record holds.
#pragma once

#include <CLI/CLI.hpp>

#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "motion/core/array.h"
#include "motion/core/error.h"
#include "motion/core/skeleton.h"
#include "motion/stream/record_source.h"

namespace app {

// Any input an app accepts (motion::RecordSource): .npy, stream, dataset folder, "-".
// `dataset_kind`: what a dataset folder yields (features, or joints from new_joints/).
std::unique_ptr<motion::RecordSource> open_input(
    const std::string& path, const std::string& split = "all",
    motion::RecordKind dataset_kind = motion::RecordKind::kFeatures);
// The output sink; refuses to write a binary stream to a terminal.
std::unique_ptr<motion::RecordSink> open_output(const std::string& path);

// Calls fn for every record of `src`, showing a progress bar. An exception thrown by fn is
// re-thrown with the record's place: "'in.npy': record 0 ('012314'): <message>".
void for_each_record(motion::RecordSource& src, const std::function<void(motion::Record&)>& fn);

// Throws motion::Error unless the record is of `kind` ("expected features, got joints").
void require_kind(const motion::Record& r, motion::RecordKind kind);
// The skeleton of features [N, D] (by D) or joints [T, J, 3] (by J); throws motion::Error
// giving the expected and the actual shape.
const motion::Skeleton& skeleton_of_features(const motion::FloatArray& feats);
const motion::Skeleton& skeleton_of_joints(const motion::FloatArray& joints);
// Throws motion::Error naming the first NaN/inf (frame and column) of a float payload.
void require_finite(const motion::FloatArray& a, const char* what);

// --shard I/N of a batch job. Without the flag, the shard comes from torchrun's RANK/WORLD_SIZE
// or Slurm's SLURM_PROCID/SLURM_NTASKS when they are set, else 0/1 (everything).
CLI::Option* add_shard(CLI::App& cli, std::string& spec);
motion::ShardSpec resolve_shard(const std::string& spec);

// An input limited to one shard's contiguous block of records (motion::shard_range), with each
// record's place in the whole input. With shard 0/1 it is the plain input (stdin included).
class ShardedInput {
 public:
  ShardedInput(const std::string& path, const std::string& split, const motion::ShardSpec& shard,
               motion::RecordKind dataset_kind = motion::RecordKind::kFeatures);
  // The next record of the block and its index in the whole input; nullopt after the block.
  std::optional<motion::Record> next();
  int64_t index() const { return index_ - 1; }  // of the record last returned
  int64_t begin() const { return begin_; }
  const std::string& what() const { return src_->what(); }
  // "'<input>': record <index> ('<name>')" for errors.
  std::string where(const motion::Record& r) const;

 private:
  std::unique_ptr<motion::RecordSource> src_;
  int64_t begin_ = 0, end_ = -1, index_ = 0;
};

// for_each_record over a shard's block (errors name the record's place in the whole input).
void for_each_record(ShardedInput& src, const std::function<void(motion::Record&)>& fn);

}  // namespace app

#include "record_io.h"

#include <fmt/format.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>

#include "app.h"
#include "motion/core/error.h"
#include "motion/io/file.h"
#include "progress.h"

namespace app {

std::unique_ptr<motion::RecordSource> open_input(const std::string& path, const std::string& split,
                                                 motion::RecordKind dataset_kind) {
  if (motion::is_std_stream(path) && isatty(STDIN_FILENO))
    throw motion::Error("no input: give a file or folder, or pipe a record stream into stdin");
  return std::make_unique<motion::RecordSource>(path, split, dataset_kind);
}

std::unique_ptr<motion::RecordSink> open_output(const std::string& path) {
  if (motion::is_std_stream(path) && isatty(STDOUT_FILENO))
    throw motion::Error("refusing to write a binary record stream to a terminal: use -o FILE or a pipe");
  return std::make_unique<motion::RecordSink>(path);
}

void for_each_record(motion::RecordSource& src, const std::function<void(motion::Record&)>& fn) {
  Progress progress(tool_name(), src.n_known());
  int64_t index = 0;
  while (auto r = src.next()) {
    try {
      fn(*r);
    } catch (const std::exception& e) {
      const std::string where = r->name.empty()
                                    ? fmt::format("{}: record {}", src.what(), index)
                                    : fmt::format("{}: record {} ('{}')", src.what(), index, r->name);
      throw motion::Error(fmt::format("{}: {}", where, e.what()));
    }
    ++index;
    progress.tick();
  }
}

void require_kind(const motion::Record& r, motion::RecordKind kind) {
  if (r.kind != kind)
    throw motion::Error(fmt::format("expected {}, got {} of shape {}", motion::record_kind_name(kind),
                                    motion::record_kind_name(r.kind), motion::shape_str(r.payload.shape)));
}

const motion::Skeleton& skeleton_of_features(const motion::FloatArray& feats) {
  if (feats.ndim() != 2)
    throw motion::Error(fmt::format("expected features [N, D], got {}", motion::shape_str(feats.shape)));
  return motion::Skeleton::by_feature_dim(static_cast<int>(feats.dim(1)));
}

const motion::Skeleton& skeleton_of_joints(const motion::FloatArray& joints) {
  if (joints.ndim() != 3 || joints.dim(2) != 3)
    throw motion::Error(fmt::format("expected joints [T, J, 3], got {}", motion::shape_str(joints.shape)));
  return motion::Skeleton::by_joint_count(static_cast<int>(joints.dim(1)));
}

void require_finite(const motion::FloatArray& a, const char* what) {
  const int64_t row = a.ndim() > 1 ? a.numel() / std::max<int64_t>(1, a.dim(0)) : 1;
  for (int64_t i = 0; i < a.numel(); ++i) {
    if (!std::isfinite(a.data[i]))
      throw motion::Error(fmt::format("{}: expected finite values, got {} at frame {}, column {}", what,
                                      a.data[i], i / row, i % row));
  }
}

CLI::Option* add_shard(CLI::App& cli, std::string& spec) {
  return cli
      .add_option("--shard", spec,
                  "Process only shard I of N: the I-th of N contiguous blocks of the input's records, so that the "
                  "outputs of shards 0..N-1 concatenated in order are the single-process output (each record's "
                  "seed depends on the record, not on the shard). Default: RANK/WORLD_SIZE or "
                  "SLURM_PROCID/SLURM_NTASKS when set")
      ->type_name("I/N");
}

motion::ShardSpec resolve_shard(const std::string& spec) {
  if (!spec.empty()) return motion::parse_shard(spec);
  for (auto [r, w] : {std::pair{"RANK", "WORLD_SIZE"}, std::pair{"SLURM_PROCID", "SLURM_NTASKS"}}) {
    const char* rv = std::getenv(r);
    const char* wv = std::getenv(w);
    if (rv && wv && *rv && *wv) return motion::parse_shard(fmt::format("{}/{}", rv, wv));
  }
  return {};
}

ShardedInput::ShardedInput(const std::string& path, const std::string& split, const motion::ShardSpec& shard,
                           motion::RecordKind dataset_kind) {
  if (shard.count > 1) {
    std::tie(begin_, end_) = motion::shard_range(motion::count_records(path, split, dataset_kind), shard.index,
                                                 shard.count);
    if (shard.index > 0) info("shard {}/{}: records {}..{}", shard.index, shard.count, begin_, end_ - 1);
  }
  src_ = open_input(path, split, dataset_kind);
}

std::optional<motion::Record> ShardedInput::next() {
  while (end_ < 0 || index_ < end_) {
    auto r = src_->next();
    if (!r) return std::nullopt;
    if (index_++ >= begin_) return r;
  }
  return std::nullopt;
}

void for_each_record(ShardedInput& src, const std::function<void(motion::Record&)>& fn) {
  Progress progress(tool_name(), -1);
  while (auto r = src.next()) {
    try {
      fn(*r);
    } catch (const std::exception& e) {
      throw motion::Error(fmt::format("{}: {}", src.where(*r), e.what()));
    }
    progress.tick();
  }
}

std::string ShardedInput::where(const motion::Record& r) const {
  return r.name.empty() ? fmt::format("{}: record {}", what(), index())
                        : fmt::format("{}: record {} ('{}')", what(), index(), r.name);
}

}  // namespace app

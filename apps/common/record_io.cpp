#include "record_io.h"

#include <fmt/format.h>
#include <unistd.h>

#include <cmath>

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

}  // namespace app

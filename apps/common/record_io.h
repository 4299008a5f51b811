// Record I/O for the apps: open inputs and outputs, walk records with error context and a
// progress bar, and check what a record holds.
#pragma once

#include <functional>
#include <memory>
#include <string>

#include "motion/core/array.h"
#include "motion/core/error.h"
#include "motion/stream/record_source.h"
#include "motion/core/skeleton.h"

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

}  // namespace app

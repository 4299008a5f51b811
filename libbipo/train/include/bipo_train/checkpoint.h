// The last checkpoint of a training run is two files: the weights (last.tok, last.safetensors)
// and the optimizer state (last.state), each renamed into place when complete. A kill between
// the two writes would leave weights one checkpoint ahead of the state. To keep a matching pair,
// the run keeps the weights that last.state matches as `prev` (last.prev.tok, ...) until the new
// state is in place, and a resume picks whichever of the two the state matches.
#pragma once

#include <torch/serialize.h>

#include <cstdint>
#include <functional>
#include <string>

namespace bipo_train {

// Saves a training state to `path` through a temporary file renamed into place. On failure (a
// full disk) the temporary file is removed and bipo::Error names `path` in one line.
void save_state_archive(torch::serialize::OutputArchive& ar, const std::string& path);

// Before overwriting `last`: makes `prev` a copy of it (a hard link where the file system has
// them, else a copy renamed into place). Nothing happens when `last` does not exist.
void keep_previous_checkpoint(const std::string& last, const std::string& prev);

// The iteration recorded in a training state file (VQTrainer or TransformerTrainer save_state).
// Throws bipo::Error naming the file when it cannot be read.
int64_t state_iteration(const std::string& state);

// On resume: makes `last` the weights that `state` matches. When `iteration_of(last)` is the
// state's iteration, nothing changes; when `prev`'s is (a run killed between its two checkpoint
// writes), `prev` is renamed over `last` and the function returns true. Else throws bipo::Error
// naming the files and their iterations.
bool match_checkpoint_to_state(const std::string& last, const std::string& prev,
                               const std::string& state,
                               const std::function<int64_t(const std::string&)>& iteration_of);

// On resume: drops the rows of a CSV log (header, then rows that start with the iteration) after
// `iteration`, which a killed run logged past its last checkpoint and the resumed run logs again.
void trim_log(const std::string& csv, int64_t iteration);

}  // namespace bipo_train

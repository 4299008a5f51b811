// The contents of a torch.save() zip checkpoint read without LibTorch: which tensors it holds,
// their storages (zip entries), dtypes, sizes, strides and offsets, all checked against the
// archive. read_torch_checkpoint (bipo/state_dict.h) builds the tensors from this index; the
// fuzz targets use it alone.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "motion/io/zip.h"

namespace bipo {

struct TorchStorageRef {
  std::string type;   // "FloatStorage", "HalfStorage", ... (a torch.*Storage of the allow-list)
  int elem_size = 0;  // bytes per element
  std::string key;    // persistent id key: the entry is "<archive>/data/<key>"
  std::string entry;  // that zip entry's name; it exists and holds numel * elem_size bytes or more
  int64_t numel = 0;
};

struct TorchTensorRef {
  TorchStorageRef storage;
  int64_t offset = 0;                  // in elements
  std::vector<int64_t> sizes, strides;  // equal length, sizes >= 0
  int64_t numel = 0;                   // product of sizes; every element lies inside the storage
};

// Bytes per element of an allow-listed storage type ("FloatStorage" -> 4), 0 when not one.
int torch_storage_elem_size(const std::string& type);

// Reads data.pkl of `zip` with the restricted unpickler (motion/io/pickle.h) and torch's
// allow-list (OrderedDict, _rebuild_tensor_v2, _rebuild_parameter, torch.*Storage): nothing in
// the file can run code. `key` selects a nested dict ("net"); empty = the top level must be a
// dict of tensors. Throws bipo::Error naming the archive on anything else: no data.pkl, a
// big-endian file, a malformed pickle (with its offset), a refused global, a tensor that reads
// outside its storage, a storage entry that is missing or too short, a key that is not there.
std::map<std::string, TorchTensorRef> read_torch_checkpoint_index(const motion::ZipReader& zip,
                                                                   const std::string& key);

}  // namespace bipo

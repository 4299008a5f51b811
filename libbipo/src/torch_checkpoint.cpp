// read_torch_checkpoint: the checkpoint index (bipo/torch_checkpoint_index.h: the zip reader plus
// the restricted unpickler with torch's allow-list), then one tensor per entry from the storage
// bytes.
#include <fmt/format.h>

#include <cstring>
#include <memory>
#include <unordered_map>

#include "bipo/error.h"
#include "bipo/state_dict.h"
#include "bipo/torch_checkpoint_index.h"
#include "motion/core/error.h"
#include "motion/io/zip.h"

namespace bipo {
namespace {

struct StorageType {
  const char* name;
  torch::ScalarType type;
};
constexpr StorageType kStorageTypes[] = {
    {"FloatStorage", torch::kFloat32}, {"DoubleStorage", torch::kFloat64},
    {"HalfStorage", torch::kFloat16},  {"BFloat16Storage", torch::kBFloat16},
    {"LongStorage", torch::kInt64},    {"IntStorage", torch::kInt32},
    {"ShortStorage", torch::kInt16},   {"CharStorage", torch::kInt8},
    {"ByteStorage", torch::kUInt8},    {"BoolStorage", torch::kBool},
};

torch::ScalarType storage_dtype(const std::string& type) {
  for (const auto& st : kStorageTypes)
    if (type == st.name) return st.type;
  throw Error(fmt::format("unknown storage type '{}'", type));
}

}  // namespace

StateDict read_torch_checkpoint(const std::string& path, const std::string& key) {
  std::unique_ptr<motion::ZipReader> zip;
  try {
    zip = std::make_unique<motion::ZipReader>(motion::ZipReader::open(path));
  } catch (const motion::Error& e) {
    throw Error(fmt::format("{} (a torch.save() checkpoint is a zip archive; legacy pre-1.6 files "
                            "are not supported)",
                            e.what()));
  }
  const auto index = read_torch_checkpoint_index(*zip, key);
  // The storage bytes as 1-d tensors, read once per entry.
  std::unordered_map<std::string, torch::Tensor> storages;
  StateDict out;
  for (const auto& [name, ref] : index) {
    const auto& st = ref.storage;
    const torch::ScalarType dtype = storage_dtype(st.type);
    if (ref.numel == 0) {
      out[name] = torch::empty(ref.sizes, torch::TensorOptions().dtype(dtype));
      continue;
    }
    try {
      auto it = storages.find(st.entry);
      if (it == storages.end()) {
        std::vector<uint8_t> bytes;
        try {
          bytes = zip->read(st.entry);
        } catch (const motion::Error& e) {
          throw Error(e.what());
        }
        const uint64_t need = static_cast<uint64_t>(st.numel) * static_cast<uint64_t>(st.elem_size);
        if (need > bytes.size())
          throw Error(fmt::format("storage '{}' of {} {} elements needs {} bytes, its entry has {}",
                                  st.key, st.numel, st.type, need, bytes.size()));
        // The whole entry: every reference to it has been checked to fit (the index).
        const int64_t n_all = static_cast<int64_t>(bytes.size() / st.elem_size);
        auto t = torch::empty({n_all}, torch::TensorOptions().dtype(dtype));
        std::memcpy(t.data_ptr(), bytes.data(), static_cast<size_t>(n_all) * st.elem_size);
        it = storages.emplace(st.entry, t).first;
      }
      out[name] = it->second.as_strided(ref.sizes, ref.strides, ref.offset)
                      .clone(at::MemoryFormat::Contiguous);
    } catch (const Error& e) {
      throw Error(fmt::format("{}: tensor '{}': {}", zip->what(), name, e.what()));
    } catch (const std::exception& e) {
      // torch's own errors, e.g. an allocation that fails for a tensor whose strides repeat a
      // small storage many times.
      throw Error(fmt::format("{}: tensor '{}' of size {}: {}", zip->what(), name,
                              fmt::join(ref.sizes, "x"), e.what()));
    }
  }
  return out;
}

}  // namespace bipo

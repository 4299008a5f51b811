// read_torch_checkpoint: a zip reader (motion/io/zip.h) plus the restricted unpickler of
// motion/io/pickle.h with torch's allow-list.
//
// torch.save() writes a zip archive "<name>/data.pkl" (a protocol-2 pickle) with every storage
// in "<name>/data/<key>". torch::pickle_load cannot read state_dict files (it fails on the
// OrderedDict state), so we interpret the pickle ourselves: the core reads the opcodes and
// TorchHooks allows only OrderedDict, _rebuild_tensor_v2, _rebuild_parameter and the
// torch.*Storage types; nothing in the file can run code. Every malformed input throws
// bipo::Error.
#include <fmt/format.h>

#include <cstring>
#include <any>
#include <memory>
#include <optional>
#include <unordered_map>

#include "bipo/error.h"
#include "bipo/state_dict.h"
#include "motion/core/error.h"
#include "motion/io/pickle.h"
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

// The allow-listed callables: the tags resolve_global gives them.
enum Fn : int64_t { kOrderedDict, kRebuildTensorV2, kRebuildParameter, kStorageType };

using motion::PickleTree;
using motion::PickleValue;
using Kind = PickleValue::Kind;

// What a persistent id ('storage', type, key, location, numel) stands for.
struct StorageRef {
  torch::ScalarType dtype;
  std::string key;
  int64_t numel;
};

bool mul_ok(int64_t a, int64_t b, int64_t* out) { return !__builtin_mul_overflow(a, b, out); }
bool add_ok(int64_t a, int64_t b, int64_t* out) { return !__builtin_add_overflow(a, b, out); }

[[noreturn]] void refuse(const std::string& msg) { throw Error(msg); }

const PickleValue& expect(const PickleValue& v, Kind k, const char* what) {
  if (v.kind != k) {
    PickleValue want;
    want.kind = k;
    refuse(fmt::format("{} is a {}, expected a {}", what, motion::pickle_kind_name(v),
                       motion::pickle_kind_name(want)));
  }
  return v;
}

// torch.save's data.pkl: tensors, storages and (Ordered)dicts. Errors thrown here get the
// archive name and the pickle offset from the core.
class TorchHooks : public motion::PickleHooks {
 public:
  TorchHooks(const motion::ZipReader& zip, std::string prefix)
      : zip_(zip), prefix_(std::move(prefix)) {}

  std::optional<int64_t> resolve_global(const std::string& module,
                                        const std::string& name) override {
    if (module == "collections" && name == "OrderedDict") return kOrderedDict;
    if (module == "torch._utils" && name == "_rebuild_tensor_v2") return kRebuildTensorV2;
    if (module == "torch._utils" && name == "_rebuild_parameter") return kRebuildParameter;
    if (module == "torch")
      for (const auto& st : kStorageTypes)
        if (name == st.name) return kStorageType;
    return std::nullopt;
  }
  std::string refusal_hint() const override {
    return "only tensors, storages and dicts can be read";
  }

  const PickleValue* reduce(PickleTree& tree, const PickleValue& fn,
                            const PickleValue& a) override {
    const auto& args = a.items;
    switch (fn.i) {
      case kOrderedDict:
        if (!args.empty()) refuse("OrderedDict called with arguments");
        return tree.make(Kind::kDict);
      case kRebuildParameter:
        if (args.size() != 3 || !is_tensor(*args[0]))
          refuse("_rebuild_parameter expects (tensor, requires_grad, hooks)");
        return args[0];
      case kRebuildTensorV2:
        return tree.make_object("tensor", rebuild_tensor(args));
      default:
        refuse("a storage type cannot be called");
    }
  }

  // Only the state of an OrderedDict (its _metadata) is expected; it is dropped.
  const PickleValue* build(PickleTree&, const PickleValue& obj, const PickleValue&) override {
    if (obj.kind != Kind::kDict)
      refuse(fmt::format("BUILD on a {} (only dict state is supported)",
                         motion::pickle_kind_name(obj)));
    return &obj;
  }

  const PickleValue* persistent_load(PickleTree& tree, const PickleValue& pid) override {
    if (pid.kind != Kind::kTuple || pid.items.size() != 5 || pid.items[0]->kind != Kind::kStr ||
        pid.items[0]->s != "storage")
      refuse("persistent id is not ('storage', type, key, location, numel)");
    const PickleValue& type = expect(*pid.items[1], Kind::kGlobal, "storage type");
    if (type.i != kStorageType) refuse("storage type is not a torch.*Storage");
    const PickleValue& key = expect(*pid.items[2], Kind::kStr, "storage key");
    const PickleValue& n = expect(*pid.items[4], Kind::kInt, "storage size");
    if (n.i < 0) refuse("negative storage size");
    torch::ScalarType dtype = torch::kFloat32;
    for (const auto& st : kStorageTypes)
      if (type.name == st.name) dtype = st.type;
    return tree.make_object("storage", StorageRef{dtype, key.s, n.i});
  }

  static bool is_tensor(const PickleValue& v) {
    return v.kind == Kind::kObject && v.type == "tensor";
  }

 private:
  static std::vector<int64_t> int_tuple(const PickleValue& v, const char* what) {
    if (v.kind != Kind::kTuple)
      refuse(fmt::format("tensor {} is a {}, expected a tuple", what,
                         motion::pickle_kind_name(v)));
    std::vector<int64_t> out;
    for (const PickleValue* x : v.items) {
      if (x->kind != Kind::kInt || x->i < 0)
        refuse(fmt::format("tensor {} holds a {} (expected non-negative ints)", what,
                           motion::pickle_kind_name(*x)));
      out.push_back(x->i);
    }
    return out;
  }

  // (storage, storage_offset, size, stride, requires_grad, backward_hooks[, metadata])
  torch::Tensor rebuild_tensor(const std::vector<const PickleValue*>& args) {
    if (args.size() != 6 && args.size() != 7)
      refuse(fmt::format("_rebuild_tensor_v2 takes 6 or 7 arguments, got {}", args.size()));
    if (args[0]->kind != Kind::kObject || args[0]->type != "storage")
      refuse(fmt::format("tensor storage is a {}, expected a storage",
                         motion::pickle_kind_name(*args[0])));
    const auto& st = std::any_cast<const StorageRef&>(args[0]->object);
    const PickleValue& off = expect(*args[1], Kind::kInt, "tensor storage offset");
    const auto sizes = int_tuple(*args[2], "size");
    const auto strides = int_tuple(*args[3], "stride");
    if (sizes.size() != strides.size())
      refuse(fmt::format("tensor has {} sizes but {} strides", sizes.size(), strides.size()));
    if (off.i < 0) refuse("negative storage offset");
    int64_t numel = 1, last = off.i;
    for (size_t d = 0; d < sizes.size(); ++d) {
      int64_t span = 0;
      if (!mul_ok(numel, sizes[d], &numel)) refuse("tensor size overflows");
      if (sizes[d] > 0 && (!mul_ok(sizes[d] - 1, strides[d], &span) || !add_ok(last, span, &last)))
        refuse("tensor extent overflows");
    }
    if (numel > 0 && last >= st.numel)
      refuse(fmt::format("tensor of size {} stride {} at offset {} reads element {} of a "
                         "{}-element storage '{}'",
                         fmt::join(sizes, "x"), fmt::join(strides, "x"), off.i, last, st.numel,
                         st.key));
    if (numel == 0) return torch::empty(sizes, torch::TensorOptions().dtype(st.dtype));
    return storage(st).as_strided(sizes, strides, off.i).clone(at::MemoryFormat::Contiguous);
  }

  // The storage bytes as a 1-d tensor, read once per key.
  torch::Tensor storage(const StorageRef& st) {
    const std::string name = prefix_ + "data/" + st.key;
    auto it = storages_.find(name);
    if (it == storages_.end()) {
      const motion::ZipEntry* e = zip_.find(name);
      if (!e) refuse(fmt::format("storage '{}' has no entry '{}' in the archive", st.key, name));
      const std::vector<uint8_t> bytes = zip_.read(*e);
      const int64_t elem = static_cast<int64_t>(c10::elementSize(st.dtype));
      int64_t need = 0;
      if (!mul_ok(st.numel, elem, &need) || static_cast<uint64_t>(need) > bytes.size())
        refuse(fmt::format("storage '{}' of {} {} elements needs {} bytes, its entry has {}",
                           st.key, st.numel, c10::toString(st.dtype), need, bytes.size()));
      auto t = torch::empty({st.numel}, torch::TensorOptions().dtype(st.dtype));
      if (need) std::memcpy(t.data_ptr(), bytes.data(), static_cast<size_t>(need));
      it = storages_.emplace(name, std::make_pair(t, st.dtype)).first;
    }
    if (it->second.second != st.dtype || it->second.first.numel() < st.numel)
      refuse(fmt::format("storage '{}' is used with two dtypes or sizes", st.key));
    return it->second.first;
  }

  const motion::ZipReader& zip_;
  std::string prefix_;
  std::unordered_map<std::string, std::pair<torch::Tensor, torch::ScalarType>> storages_;
};

std::string dict_keys(const PickleValue& d) {
  std::string out;
  for (const auto& [k, v] : d.dict) {
    if (!out.empty()) out += ", ";
    out += k->kind == Kind::kStr ? "'" + k->s + "'" : "<" + motion::pickle_kind_name(*k) + ">";
  }
  return out.empty() ? "none" : out;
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
  // Records are "<archive>/data.pkl", "<archive>/data/<key>", "<archive>/byteorder"...
  std::string prefix;
  const motion::ZipEntry* pkl = nullptr;
  for (const auto& e : zip->entries()) {
    const auto slash = e.name.find('/');
    if (slash != std::string::npos && e.name.compare(slash, std::string::npos, "/data.pkl") == 0) {
      prefix = e.name.substr(0, slash + 1);
      pkl = &e;
      break;
    }
  }
  if (!pkl) throw Error(zip->what() + ": no '<archive>/data.pkl' entry: not a torch.save() file");
  if (const auto* bo = zip->find(prefix + "byteorder")) {
    std::vector<uint8_t> b;
    try {
      b = zip->read(*bo);
    } catch (const motion::Error& e) {
      throw Error(e.what());
    }
    if (std::string(b.begin(), b.end()) != "little")
      throw Error(zip->what() + ": big-endian checkpoints are not supported");
  }
  std::vector<uint8_t> pkl_bytes;
  try {
    pkl_bytes = zip->read(*pkl);
  } catch (const motion::Error& e) {
    throw Error(e.what());
  }
  TorchHooks hooks(*zip, prefix);
  PickleTree tree;
  try {
    tree = motion::unpickle(pkl_bytes, zip->what() + ": data.pkl", &hooks);
  } catch (const motion::Error& e) {
    throw Error(e.what());
  }
  const PickleValue* root = &tree.root();
  if (root->kind != Kind::kDict)
    throw Error(fmt::format("{}: the checkpoint holds a {}, expected a dict", zip->what(),
                            motion::pickle_kind_name(*root)));
  const PickleValue* sd = root;
  std::string where = "the checkpoint";
  if (!key.empty()) {
    sd = root->find(key);
    if (!sd)
      throw Error(fmt::format("{}: no key '{}' in the checkpoint (keys: {})", zip->what(), key,
                              dict_keys(*root)));
    if (sd->kind != Kind::kDict)
      throw Error(fmt::format("{}: '{}' is a {}, expected a dict of tensors", zip->what(), key,
                              motion::pickle_kind_name(*sd)));
    where = "'" + key + "'";
  }
  StateDict out;
  for (const auto& [k, v] : sd->dict) {
    if (k->kind != Kind::kStr)
      throw Error(fmt::format("{}: {} has a {} key, expected str", zip->what(), where,
                              motion::pickle_kind_name(*k)));
    if (!TorchHooks::is_tensor(*v))
      throw Error(fmt::format("{}: {} entry '{}' is a {}, expected a tensor", zip->what(), where,
                              k->s, motion::pickle_kind_name(*v)));
    out[k->s] = std::any_cast<const torch::Tensor&>(v->object);
  }
  return out;
}

}  // namespace bipo

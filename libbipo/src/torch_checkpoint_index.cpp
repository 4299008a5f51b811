// The torch.save() format: a zip archive "<name>/data.pkl" (a protocol-2 pickle) with every
// storage in "<name>/data/<key>". torch::pickle_load cannot read state_dict files (it fails on
// the OrderedDict state), so we interpret the pickle ourselves: the core reads the opcodes and
// TorchHooks allows only OrderedDict, _rebuild_tensor_v2, _rebuild_parameter and the
// torch.*Storage types. Every malformed input throws bipo::Error.
#include "bipo/torch_checkpoint_index.h"

#include <fmt/format.h>

#include <any>
#include <optional>

#include "bipo/error.h"
#include "motion/core/error.h"
#include "motion/io/pickle.h"

namespace bipo {
namespace {

struct StorageType {
  const char* name;
  int size;
};
constexpr StorageType kStorageTypes[] = {
    {"FloatStorage", 4}, {"DoubleStorage", 8}, {"HalfStorage", 2}, {"BFloat16Storage", 2},
    {"LongStorage", 8},  {"IntStorage", 4},    {"ShortStorage", 2}, {"CharStorage", 1},
    {"ByteStorage", 1},  {"BoolStorage", 1},
};

// The allow-listed callables: the tags resolve_global gives them.
enum Fn : int64_t { kOrderedDict, kRebuildTensorV2, kRebuildParameter, kStorageType };

using motion::PickleTree;
using motion::PickleValue;
using Kind = PickleValue::Kind;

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
    if (module == "torch" && torch_storage_elem_size(name)) return kStorageType;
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
    TorchStorageRef st;
    st.type = type.name;
    st.elem_size = torch_storage_elem_size(type.name);
    st.key = key.s;
    st.numel = n.i;
    st.entry = prefix_ + "data/" + st.key;
    return tree.make_object("storage", std::move(st));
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
  TorchTensorRef rebuild_tensor(const std::vector<const PickleValue*>& args) {
    if (args.size() != 6 && args.size() != 7)
      refuse(fmt::format("_rebuild_tensor_v2 takes 6 or 7 arguments, got {}", args.size()));
    if (args[0]->kind != Kind::kObject || args[0]->type != "storage")
      refuse(fmt::format("tensor storage is a {}, expected a storage",
                         motion::pickle_kind_name(*args[0])));
    TorchTensorRef t;
    t.storage = std::any_cast<const TorchStorageRef&>(args[0]->object);
    const auto& st = t.storage;
    const PickleValue& off = expect(*args[1], Kind::kInt, "tensor storage offset");
    t.sizes = int_tuple(*args[2], "size");
    t.strides = int_tuple(*args[3], "stride");
    if (t.sizes.size() != t.strides.size())
      refuse(fmt::format("tensor has {} sizes but {} strides", t.sizes.size(), t.strides.size()));
    if (off.i < 0) refuse("negative storage offset");
    t.offset = off.i;
    int64_t numel = 1, last = off.i;
    for (size_t d = 0; d < t.sizes.size(); ++d) {
      int64_t span = 0;
      if (!mul_ok(numel, t.sizes[d], &numel)) refuse("tensor size overflows");
      if (t.sizes[d] > 0 &&
          (!mul_ok(t.sizes[d] - 1, t.strides[d], &span) || !add_ok(last, span, &last)))
        refuse("tensor extent overflows");
    }
    t.numel = numel;
    if (numel > 0 && last >= st.numel)
      refuse(fmt::format("tensor of size {} stride {} at offset {} reads element {} of a "
                         "{}-element storage '{}'",
                         fmt::join(t.sizes, "x"), fmt::join(t.strides, "x"), off.i, last, st.numel,
                         st.key));
    if (numel > 0) check_storage(st);
    return t;
  }

  // The storage's entry exists and is long enough (its size from the central directory; the
  // reader checks the bytes it gets again).
  void check_storage(const TorchStorageRef& st) {
    const motion::ZipEntry* e = zip_.find(st.entry);
    if (!e) refuse(fmt::format("storage '{}' has no entry '{}' in the archive", st.key, st.entry));
    int64_t need = 0;
    if (!mul_ok(st.numel, st.elem_size, &need) || static_cast<uint64_t>(need) > e->size)
      refuse(fmt::format("storage '{}' of {} {} elements needs {} bytes, its entry has {}", st.key,
                         st.numel, st.type, need, e->size));
    const auto seen = storages_.emplace(st.entry, std::make_pair(st.type, st.numel)).first;
    if (seen->second.first != st.type || seen->second.second < st.numel)
      refuse(fmt::format("storage '{}' is used with two dtypes or sizes", st.key));
  }

  const motion::ZipReader& zip_;
  std::string prefix_;
  std::map<std::string, std::pair<std::string, int64_t>> storages_;  // entry -> (type, numel)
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

int torch_storage_elem_size(const std::string& type) {
  for (const auto& st : kStorageTypes)
    if (type == st.name) return st.size;
  return 0;
}

std::map<std::string, TorchTensorRef> read_torch_checkpoint_index(const motion::ZipReader& zip,
                                                                   const std::string& key) {
  // Records are "<archive>/data.pkl", "<archive>/data/<key>", "<archive>/byteorder"...
  std::string prefix;
  const motion::ZipEntry* pkl = nullptr;
  for (const auto& e : zip.entries()) {
    const auto slash = e.name.find('/');
    if (slash != std::string::npos && e.name.compare(slash, std::string::npos, "/data.pkl") == 0) {
      prefix = e.name.substr(0, slash + 1);
      pkl = &e;
      break;
    }
  }
  if (!pkl) throw Error(zip.what() + ": no '<archive>/data.pkl' entry: not a torch.save() file");
  std::vector<uint8_t> pkl_bytes;
  try {
    if (const auto* bo = zip.find(prefix + "byteorder")) {
      const std::vector<uint8_t> b = zip.read(*bo);
      if (std::string(b.begin(), b.end()) != "little")
        throw Error(zip.what() + ": big-endian checkpoints are not supported");
    }
    pkl_bytes = zip.read(*pkl);
  } catch (const motion::Error& e) {
    throw Error(e.what());
  }
  TorchHooks hooks(zip, prefix);
  PickleTree tree;
  try {
    tree = motion::unpickle(pkl_bytes, zip.what() + ": data.pkl", &hooks);
  } catch (const motion::Error& e) {
    throw Error(e.what());
  }
  const PickleValue* root = &tree.root();
  if (root->kind != Kind::kDict)
    throw Error(fmt::format("{}: the checkpoint holds a {}, expected a dict", zip.what(),
                            motion::pickle_kind_name(*root)));
  const PickleValue* sd = root;
  std::string where = "the checkpoint";
  if (!key.empty()) {
    sd = root->find(key);
    if (!sd)
      throw Error(fmt::format("{}: no key '{}' in the checkpoint (keys: {})", zip.what(), key,
                              dict_keys(*root)));
    if (sd->kind != Kind::kDict)
      throw Error(fmt::format("{}: '{}' is a {}, expected a dict of tensors", zip.what(), key,
                              motion::pickle_kind_name(*sd)));
    where = "'" + key + "'";
  }
  std::map<std::string, TorchTensorRef> out;
  for (const auto& [k, v] : sd->dict) {
    if (k->kind != Kind::kStr)
      throw Error(fmt::format("{}: {} has a {} key, expected str", zip.what(), where,
                              motion::pickle_kind_name(*k)));
    if (!TorchHooks::is_tensor(*v))
      throw Error(fmt::format("{}: {} entry '{}' is a {}, expected a tensor", zip.what(), where,
                              k->s, motion::pickle_kind_name(*v)));
    out[k->s] = std::any_cast<const TorchTensorRef&>(v->object);
  }
  return out;
}

}  // namespace bipo

// read_torch_checkpoint: a zip reader (motion/zip.h) plus a restricted unpickler.
//
// torch.save() writes a zip archive "<name>/data.pkl" (a protocol-2 pickle) with every storage
// in "<name>/data/<key>". torch::pickle_load cannot read state_dict files (it fails on the
// OrderedDict state), so we interpret the pickle ourselves. Only the opcodes that torch.save
// emits for (nested) dicts of tensors are accepted, and only allow-listed globals can be called:
// nothing in the file can run code. Every malformed input throws bipo::Error.
#include <fmt/format.h>

#include <cstring>
#include <memory>
#include <unordered_map>

#include "bipo/error.h"
#include "bipo/state_dict.h"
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

// The allow-listed callables.
enum class Fn { kNone, kOrderedDict, kRebuildTensorV2, kRebuildParameter, kStorageType };

struct Value {
  enum class Kind { kNone, kBool, kInt, kFloat, kString, kTuple, kList, kDict, kGlobal, kStorage,
                    kTensor };
  Kind kind = Kind::kNone;
  int64_t i = 0;  // bool, int
  double f = 0;
  std::string s;  // string, storage key
  std::vector<Value*> items;                      // tuple, list
  std::vector<std::pair<Value*, Value*>> dict;    // dict, in insertion order
  Fn fn = Fn::kNone;                              // global
  torch::ScalarType dtype = torch::kFloat32;      // global storage type, storage
  int64_t numel = 0;                              // storage
  torch::Tensor tensor;
};

const char* kind_name(Value::Kind k) {
  switch (k) {
    case Value::Kind::kNone: return "None";
    case Value::Kind::kBool: return "bool";
    case Value::Kind::kInt: return "int";
    case Value::Kind::kFloat: return "float";
    case Value::Kind::kString: return "str";
    case Value::Kind::kTuple: return "tuple";
    case Value::Kind::kList: return "list";
    case Value::Kind::kDict: return "dict";
    case Value::Kind::kGlobal: return "global";
    case Value::Kind::kStorage: return "storage";
    case Value::Kind::kTensor: return "tensor";
  }
  return "?";
}

bool mul_ok(int64_t a, int64_t b, int64_t* out) { return !__builtin_mul_overflow(a, b, out); }
bool add_ok(int64_t a, int64_t b, int64_t* out) { return !__builtin_add_overflow(a, b, out); }

class Unpickler {
 public:
  Unpickler(const motion::ZipReader& zip, std::string prefix, std::vector<uint8_t> pkl)
      : zip_(zip), prefix_(std::move(prefix)), p_(std::move(pkl)) {}

  Value* run() {
    for (;;) {
      op_pos_ = pos_;
      const uint8_t op = byte();
      switch (op) {
        case 0x80: {  // PROTO
          const int v = byte();
          if (v < 2 || v > 5) fail(fmt::format("unsupported pickle protocol {}", v));
          break;
        }
        case 0x95: take(8); break;  // FRAME (protocol 4): a size hint only
        case '.': {  // STOP
          if (stack_.size() != 1 || !marks_.empty())
            fail(fmt::format("STOP with {} values on the stack (expected 1)", stack_.size()));
          return stack_.back();
        }
        case '(': marks_.push_back(stack_.size()); break;  // MARK
        case '0': pop(); break;                             // POP
        case '1': pop_mark(); break;                        // POP_MARK
        case '2': push(top()); break;                       // DUP
        case 'N': push(make(Value::Kind::kNone)); break;
        case 0x88: push(make_int(Value::Kind::kBool, 1)); break;  // NEWTRUE
        case 0x89: push(make_int(Value::Kind::kBool, 0)); break;  // NEWFALSE
        case 'J': push(make_int(Value::Kind::kInt, static_cast<int32_t>(le(4)))); break;  // BININT
        case 'K': push(make_int(Value::Kind::kInt, le(1))); break;  // BININT1
        case 'M': push(make_int(Value::Kind::kInt, le(2))); break;  // BININT2
        case 0x8a: {  // LONG1: little-endian two's complement, up to 8 bytes here
          const int n = byte();
          if (n > 8) fail(fmt::format("LONG1 of {} bytes does not fit int64", n));
          uint64_t u = le(n);
          if (n > 0 && n < 8 && (u >> (8 * n - 1)) & 1) u |= ~uint64_t{0} << (8 * n);
          push(make_int(Value::Kind::kInt, static_cast<int64_t>(u)));
          break;
        }
        case 'G': {  // BINFLOAT, big-endian double
          uint64_t u = 0;
          for (uint8_t b : take(8)) u = (u << 8) | b;
          Value* v = make(Value::Kind::kFloat);
          std::memcpy(&v->f, &u, 8);
          push(v);
          break;
        }
        case 'X': push(make_str(take(le(4)))); break;     // BINUNICODE
        case 0x8c: push(make_str(take(le(1)))); break;    // SHORT_BINUNICODE
        case 0x8d: push(make_str(take(le(8)))); break;    // BINUNICODE8
        case 'T': push(make_str(take(le(4)))); break;     // BINSTRING
        case 'U': push(make_str(take(le(1)))); break;     // SHORT_BINSTRING
        case 'B': push(make_str(take(le(4)))); break;     // BINBYTES
        case 'C': push(make_str(take(le(1)))); break;     // SHORT_BINBYTES
        case ')': push(make(Value::Kind::kTuple)); break;  // EMPTY_TUPLE
        case 0x85: case 0x86: case 0x87: {                 // TUPLE1..3
          const size_t n = op - 0x84;
          need(n);
          Value* t = make(Value::Kind::kTuple);
          t->items.assign(stack_.end() - n, stack_.end());
          stack_.resize(stack_.size() - n);
          push(t);
          break;
        }
        case 't': {  // TUPLE
          Value* t = make(Value::Kind::kTuple);
          t->items = pop_mark();
          push(t);
          break;
        }
        case ']': push(make(Value::Kind::kList)); break;  // EMPTY_LIST
        case 'l': {                                       // LIST
          Value* t = make(Value::Kind::kList);
          t->items = pop_mark();
          push(t);
          break;
        }
        case 'a': {  // APPEND
          Value* v = pop();
          expect(top(), Value::Kind::kList, "APPEND target")->items.push_back(v);
          break;
        }
        case 'e': {  // APPENDS
          auto vs = pop_mark();
          auto& items = expect(top(), Value::Kind::kList, "APPENDS target")->items;
          items.insert(items.end(), vs.begin(), vs.end());
          break;
        }
        case '}': push(make(Value::Kind::kDict)); break;  // EMPTY_DICT
        case 'd': {                                       // DICT
          Value* d = make(Value::Kind::kDict);
          set_items(d, pop_mark());
          push(d);
          break;
        }
        case 's': {  // SETITEM
          need(3);
          Value* v = pop();
          Value* k = pop();
          set_items(expect(top(), Value::Kind::kDict, "SETITEM target"), {k, v});
          break;
        }
        case 'u': {  // SETITEMS
          auto kv = pop_mark();
          set_items(expect(top(), Value::Kind::kDict, "SETITEMS target"), kv);
          break;
        }
        case 'c': {  // GLOBAL "module\nname\n"
          const std::string module = line(), name = line();
          push(global(module, name));
          break;
        }
        case 0x93: {  // STACK_GLOBAL
          need(2);
          Value* name = expect(pop(), Value::Kind::kString, "STACK_GLOBAL name");
          Value* module = expect(pop(), Value::Kind::kString, "STACK_GLOBAL module");
          push(global(module->s, name->s));
          break;
        }
        case 'Q': push(persistent_load(pop())); break;  // BINPERSID
        case 'R': {                                     // REDUCE
          need(2);
          Value* args = expect(pop(), Value::Kind::kTuple, "REDUCE arguments");
          Value* fn = expect(pop(), Value::Kind::kGlobal, "REDUCE callable");
          push(call(fn->fn, args->items));
          break;
        }
        case 'b': {  // BUILD: only the state of an OrderedDict (its _metadata) is expected
          need(2);
          pop();
          const Value* obj = top();
          if (obj->kind != Value::Kind::kDict)
            fail(fmt::format("BUILD on a {} (only dict state is supported)", kind_name(obj->kind)));
          break;
        }
        case 'q': memo_put(le(1)); break;     // BINPUT
        case 'r': memo_put(le(4)); break;     // LONG_BINPUT
        case 0x94: memo_put(memo_.size()); break;  // MEMOIZE
        case 'h': push(memo_get(le(1))); break;    // BINGET
        case 'j': push(memo_get(le(4))); break;    // LONG_BINGET
        default:
          fail(fmt::format("unsupported pickle opcode 0x{:02x} (only dicts of tensors can be read)",
                           op));
      }
    }
  }

 private:
  [[noreturn]] void fail(const std::string& msg) const {
    throw Error(fmt::format("{}: data.pkl offset {}: {}", zip_.what(), op_pos_, msg));
  }

  uint8_t byte() {
    if (pos_ >= p_.size()) fail("pickle ends without STOP");
    return p_[pos_++];
  }
  std::vector<uint8_t> take(uint64_t n) {
    if (n > p_.size() - pos_)
      fail(fmt::format("truncated pickle: needs {} bytes, {} left", n, p_.size() - pos_));
    std::vector<uint8_t> out(p_.begin() + pos_, p_.begin() + pos_ + n);
    pos_ += n;
    return out;
  }
  uint64_t le(int n) {
    const auto b = take(n);
    uint64_t u = 0;
    for (int i = n - 1; i >= 0; --i) u = (u << 8) | b[i];
    return u;
  }
  std::string line() {
    std::string s;
    for (;;) {
      const uint8_t c = byte();
      if (c == '\n') return s;
      if (s.size() > 256) fail("GLOBAL name too long");
      s.push_back(static_cast<char>(c));
    }
  }

  Value* make(Value::Kind k) {
    if (arena_.size() > kMaxValues) fail("too many pickle objects");
    arena_.push_back(std::make_unique<Value>());
    arena_.back()->kind = k;
    return arena_.back().get();
  }
  Value* make_int(Value::Kind k, int64_t i) {
    Value* v = make(k);
    v->i = i;
    return v;
  }
  Value* make_str(const std::vector<uint8_t>& b) {
    Value* v = make(Value::Kind::kString);
    v->s.assign(b.begin(), b.end());
    return v;
  }

  void push(Value* v) { stack_.push_back(v); }
  void need(size_t n) const {
    const size_t floor = marks_.empty() ? 0 : marks_.back();
    if (stack_.size() < floor + n) fail("pickle stack underflow");
  }
  Value* top() const {
    need(1);
    return stack_.back();
  }
  Value* pop() {
    need(1);
    Value* v = stack_.back();
    stack_.pop_back();
    return v;
  }
  std::vector<Value*> pop_mark() {
    if (marks_.empty()) fail("no MARK on the stack");
    const size_t m = marks_.back();
    marks_.pop_back();
    std::vector<Value*> out(stack_.begin() + m, stack_.end());
    stack_.resize(m);
    return out;
  }
  Value* expect(Value* v, Value::Kind k, const char* what) const {
    if (v->kind != k)
      fail(fmt::format("{} is a {}, expected a {}", what, kind_name(v->kind), kind_name(k)));
    return v;
  }
  void set_items(Value* d, const std::vector<Value*>& kv) {
    if (kv.size() % 2) fail("odd number of values for dict items");
    for (size_t i = 0; i < kv.size(); i += 2) {
      bool replaced = false;
      if (kv[i]->kind == Value::Kind::kString)
        for (auto& [k, v] : d->dict)
          if (k->kind == Value::Kind::kString && k->s == kv[i]->s) {
            v = kv[i + 1];
            replaced = true;
          }
      if (!replaced) d->dict.emplace_back(kv[i], kv[i + 1]);
    }
  }
  void memo_put(uint64_t id) { memo_[id] = top(); }
  Value* memo_get(uint64_t id) const {
    const auto it = memo_.find(id);
    if (it == memo_.end()) fail(fmt::format("memo entry {} was never stored", id));
    return it->second;
  }

  Value* global(const std::string& module, const std::string& name) {
    Value* g = make(Value::Kind::kGlobal);
    if (module == "collections" && name == "OrderedDict") {
      g->fn = Fn::kOrderedDict;
    } else if (module == "torch._utils" && name == "_rebuild_tensor_v2") {
      g->fn = Fn::kRebuildTensorV2;
    } else if (module == "torch._utils" && name == "_rebuild_parameter") {
      g->fn = Fn::kRebuildParameter;
    } else if (module == "torch") {
      for (const auto& st : kStorageTypes)
        if (name == st.name) {
          g->fn = Fn::kStorageType;
          g->dtype = st.type;
        }
    }
    if (g->fn == Fn::kNone)
      fail(fmt::format("global '{}.{}' is not allowed (only tensors, storages and dicts can be "
                       "read)",
                       module, name));
    return g;
  }

  std::vector<int64_t> int_tuple(const Value* v, const char* what) const {
    if (v->kind != Value::Kind::kTuple)
      fail(fmt::format("tensor {} is a {}, expected a tuple", what, kind_name(v->kind)));
    std::vector<int64_t> out;
    for (const Value* x : v->items) {
      if (x->kind != Value::Kind::kInt || x->i < 0)
        fail(fmt::format("tensor {} holds a {} (expected non-negative ints)", what,
                         kind_name(x->kind)));
      out.push_back(x->i);
    }
    return out;
  }

  Value* call(Fn fn, const std::vector<Value*>& args) {
    switch (fn) {
      case Fn::kOrderedDict:
        if (!args.empty()) fail("OrderedDict called with arguments");
        return make(Value::Kind::kDict);
      case Fn::kRebuildParameter:
        if (args.size() != 3 || args[0]->kind != Value::Kind::kTensor)
          fail("_rebuild_parameter expects (tensor, requires_grad, hooks)");
        return args[0];
      case Fn::kRebuildTensorV2: {
        // (storage, storage_offset, size, stride, requires_grad, backward_hooks[, metadata])
        if (args.size() != 6 && args.size() != 7)
          fail(fmt::format("_rebuild_tensor_v2 takes 6 or 7 arguments, got {}", args.size()));
        const Value* st = expect(args[0], Value::Kind::kStorage, "tensor storage");
        const Value* off = expect(args[1], Value::Kind::kInt, "tensor storage offset");
        const auto sizes = int_tuple(args[2], "size");
        const auto strides = int_tuple(args[3], "stride");
        if (sizes.size() != strides.size())
          fail(fmt::format("tensor has {} sizes but {} strides", sizes.size(), strides.size()));
        if (off->i < 0) fail("negative storage offset");
        int64_t numel = 1, last = off->i;
        for (size_t d = 0; d < sizes.size(); ++d) {
          int64_t span = 0;
          if (!mul_ok(numel, sizes[d], &numel)) fail("tensor size overflows");
          if (sizes[d] > 0 && (!mul_ok(sizes[d] - 1, strides[d], &span) || !add_ok(last, span, &last)))
            fail("tensor extent overflows");
        }
        if (numel > 0 && last >= st->numel)
          fail(fmt::format("tensor of size {} stride {} at offset {} reads element {} of a {}-element "
                           "storage '{}'",
                           fmt::join(sizes, "x"), fmt::join(strides, "x"), off->i, last, st->numel,
                           st->s));
        Value* t = make(Value::Kind::kTensor);
        if (numel == 0) {
          t->tensor = torch::empty(sizes, torch::TensorOptions().dtype(st->dtype));
        } else {
          t->tensor = storage(st).as_strided(sizes, strides, off->i).clone(at::MemoryFormat::Contiguous);
        }
        return t;
      }
      default:
        fail("a storage type cannot be called");
    }
  }

  // ('storage', storage_type, key, location, numel)
  Value* persistent_load(const Value* pid) {
    if (pid->kind != Value::Kind::kTuple || pid->items.size() != 5 ||
        pid->items[0]->kind != Value::Kind::kString || pid->items[0]->s != "storage")
      fail("persistent id is not ('storage', type, key, location, numel)");
    const Value* type = expect(pid->items[1], Value::Kind::kGlobal, "storage type");
    if (type->fn != Fn::kStorageType) fail("storage type is not a torch.*Storage");
    const Value* key = expect(pid->items[2], Value::Kind::kString, "storage key");
    const Value* n = expect(pid->items[4], Value::Kind::kInt, "storage size");
    if (n->i < 0) fail("negative storage size");
    Value* s = make(Value::Kind::kStorage);
    s->dtype = type->dtype;
    s->s = key->s;
    s->numel = n->i;
    return s;
  }

  // The storage bytes as a 1-d tensor, read once per key.
  torch::Tensor storage(const Value* st) {
    const std::string name = prefix_ + "data/" + st->s;
    auto it = storages_.find(name);
    if (it == storages_.end()) {
      const motion::ZipEntry* e = zip_.find(name);
      if (!e) fail(fmt::format("storage '{}' has no entry '{}' in the archive", st->s, name));
      std::vector<uint8_t> bytes;
      try {
        bytes = zip_.read(*e);
      } catch (const motion::Error& err) {
        throw Error(err.what());
      }
      const int64_t elem = static_cast<int64_t>(c10::elementSize(st->dtype));
      int64_t need = 0;
      if (!mul_ok(st->numel, elem, &need) || static_cast<uint64_t>(need) > bytes.size())
        fail(fmt::format("storage '{}' of {} {} elements needs {} bytes, its entry has {}", st->s,
                         st->numel, c10::toString(st->dtype), need, bytes.size()));
      auto t = torch::empty({st->numel}, torch::TensorOptions().dtype(st->dtype));
      if (need) std::memcpy(t.data_ptr(), bytes.data(), static_cast<size_t>(need));
      it = storages_.emplace(name, std::make_pair(t, st->dtype)).first;
    }
    if (it->second.second != st->dtype || it->second.first.numel() < st->numel)
      fail(fmt::format("storage '{}' is used with two dtypes or sizes", st->s));
    return it->second.first;
  }

  static constexpr size_t kMaxValues = 50'000'000;
  const motion::ZipReader& zip_;
  std::string prefix_;
  std::vector<uint8_t> p_;
  size_t pos_ = 0, op_pos_ = 0;
  std::vector<Value*> stack_;
  std::vector<size_t> marks_;
  std::unordered_map<uint64_t, Value*> memo_;
  std::vector<std::unique_ptr<Value>> arena_;
  std::unordered_map<std::string, std::pair<torch::Tensor, torch::ScalarType>> storages_;
};

std::string dict_keys(const Value* d) {
  std::string out;
  for (const auto& [k, v] : d->dict) {
    if (!out.empty()) out += ", ";
    out += k->kind == Value::Kind::kString ? "'" + k->s + "'" : std::string("<") + kind_name(k->kind) + ">";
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
  Unpickler up(*zip, prefix, std::move(pkl_bytes));
  const Value* root = up.run();
  if (root->kind != Value::Kind::kDict)
    throw Error(fmt::format("{}: the checkpoint holds a {}, expected a dict", zip->what(),
                            kind_name(root->kind)));
  const Value* sd = root;
  std::string where = "the checkpoint";
  if (!key.empty()) {
    sd = nullptr;
    for (const auto& [k, v] : root->dict)
      if (k->kind == Value::Kind::kString && k->s == key) sd = v;
    if (!sd)
      throw Error(fmt::format("{}: no key '{}' in the checkpoint (keys: {})", zip->what(), key,
                              dict_keys(root)));
    if (sd->kind != Value::Kind::kDict)
      throw Error(fmt::format("{}: '{}' is a {}, expected a dict of tensors", zip->what(), key,
                              kind_name(sd->kind)));
    where = "'" + key + "'";
  }
  StateDict out;
  for (const auto& [k, v] : sd->dict) {
    if (k->kind != Value::Kind::kString)
      throw Error(fmt::format("{}: {} has a {} key, expected str", zip->what(), where,
                              kind_name(k->kind)));
    if (v->kind != Value::Kind::kTensor)
      throw Error(fmt::format("{}: {} entry '{}' is a {}, expected a tensor", zip->what(), where,
                              k->s, kind_name(v->kind)));
    out[k->s] = v->tensor;
  }
  return out;
}

}  // namespace bipo

#include "motion/io/pickle.h"

#include <fmt/format.h>

#include <cstring>
#include <stdexcept>
#include <unordered_map>

#include "motion/core/error.h"

namespace motion {

const PickleValue* PickleValue::find(const std::string& key) const {
  for (const auto& [k, v] : dict)
    if (k->kind == Kind::kStr && k->s == key) return v;
  return nullptr;
}

std::string pickle_kind_name(const PickleValue& v) {
  switch (v.kind) {
    case PickleValue::Kind::kNone: return "None";
    case PickleValue::Kind::kBool: return "bool";
    case PickleValue::Kind::kInt: return "int";
    case PickleValue::Kind::kFloat: return "float";
    case PickleValue::Kind::kStr: return "str";
    case PickleValue::Kind::kTuple: return "tuple";
    case PickleValue::Kind::kList: return "list";
    case PickleValue::Kind::kDict: return "dict";
    case PickleValue::Kind::kGlobal: return "global";
    case PickleValue::Kind::kObject: return v.type;
  }
  return "?";
}

PickleTree::PickleTree() = default;
PickleTree::~PickleTree() = default;
PickleTree::PickleTree(PickleTree&&) noexcept = default;
PickleTree& PickleTree::operator=(PickleTree&&) noexcept = default;

PickleValue* PickleTree::make(PickleValue::Kind kind) {
  if (arena_.size() >= kMaxPickleValues)
    throw std::runtime_error(fmt::format("too many pickle objects (limit {})", kMaxPickleValues));
  arena_.push_back(std::make_unique<PickleValue>());
  arena_.back()->kind = kind;
  return arena_.back().get();
}

PickleValue* PickleTree::make_object(std::string type, std::any payload) {
  PickleValue* v = make(PickleValue::Kind::kObject);
  v->type = std::move(type);
  v->object = std::move(payload);
  return v;
}

std::optional<int64_t> PickleHooks::resolve_global(const std::string&, const std::string&) {
  return std::nullopt;
}
const PickleValue* PickleHooks::reduce(PickleTree&, const PickleValue& callable,
                                       const PickleValue&) {
  throw std::runtime_error(
      fmt::format("REDUCE of '{}.{}' is not allowed", callable.s, callable.name));
}
const PickleValue* PickleHooks::build(PickleTree&, const PickleValue& obj, const PickleValue&) {
  throw std::runtime_error(fmt::format("BUILD on a {} is not allowed", pickle_kind_name(obj)));
}
const PickleValue* PickleHooks::persistent_load(PickleTree&, const PickleValue&) {
  throw std::runtime_error("persistent ids (BINPERSID) are not allowed");
}

namespace {

using Kind = PickleValue::Kind;

// Errors inside the reader carry only the reason; PickleReader::run adds the file and offset.
[[noreturn]] void fail(const std::string& msg) { throw std::runtime_error(msg); }

}  // namespace

class PickleReader {
 public:
  PickleReader(const std::vector<uint8_t>& data, PickleHooks& hooks) : p_(data), hooks_(hooks) {}

  size_t op_pos() const { return op_pos_; }

  PickleTree run() {
    for (;;) {
      op_pos_ = pos_;
      if (step()) break;
    }
    return std::move(tree_);
  }

 private:
  // Executes one opcode; true at STOP.
  bool step() {
    const uint8_t op = byte();
    switch (op) {
      case 0x80: {  // PROTO
        const int v = byte();
        if (v > 5) fail(fmt::format("unsupported pickle protocol {}", v));
        break;
      }
      case 0x95: take(8); break;  // FRAME (protocol 4): a size hint only
      case '.': {                 // STOP
        if (stack_.size() != 1 || !marks_.empty())
          fail(fmt::format("STOP with {} values on the stack (expected 1)", stack_.size()));
        tree_.root_ = stack_.back();
        return true;
      }
      case '(':  // MARK
        if (marks_.size() >= kMaxPickleMarks)
          fail(fmt::format("more than {} nested MARKs", kMaxPickleMarks));
        marks_.push_back(stack_.size());
        break;
      case '0': pop(); break;       // POP
      case '1': pop_mark(); break;  // POP_MARK
      case '2': push(top()); break;  // DUP
      case 'N': push(make(Kind::kNone)); break;
      case 0x88: push(make_int(Kind::kBool, 1)); break;  // NEWTRUE
      case 0x89: push(make_int(Kind::kBool, 0)); break;  // NEWFALSE
      case 'J': push(make_int(Kind::kInt, static_cast<int32_t>(le(4)))); break;  // BININT
      case 'K': push(make_int(Kind::kInt, static_cast<int64_t>(le(1)))); break;  // BININT1
      case 'M': push(make_int(Kind::kInt, static_cast<int64_t>(le(2)))); break;  // BININT2
      case 0x8a: {  // LONG1: little-endian two's complement, up to 8 bytes here
        const int n = byte();
        if (n > 8) fail(fmt::format("LONG1 of {} bytes does not fit int64", n));
        uint64_t u = le(n);
        if (n > 0 && n < 8 && ((u >> (8 * n - 1)) & 1)) u |= ~uint64_t{0} << (8 * n);
        push(make_int(Kind::kInt, static_cast<int64_t>(u)));
        break;
      }
      case 'G': {  // BINFLOAT, big-endian double
        uint64_t u = 0;
        const uint8_t* b = take(8);
        for (int k = 0; k < 8; ++k) u = (u << 8) | b[k];
        PickleValue* v = make(Kind::kFloat);
        std::memcpy(&v->f, &u, 8);
        push(v);
        break;
      }
      case 'X': push(make_str(le(4))); break;   // BINUNICODE
      case 0x8c: push(make_str(le(1))); break;  // SHORT_BINUNICODE
      case 0x8d: push(make_str(le(8))); break;  // BINUNICODE8
      case 'T': push(make_str(le(4))); break;   // BINSTRING (Python 2 str)
      case 'U': push(make_str(le(1))); break;   // SHORT_BINSTRING
      case 'B': push(make_str(le(4))); break;   // BINBYTES
      case 'C': push(make_str(le(1))); break;   // SHORT_BINBYTES
      case ')': push(make(Kind::kTuple)); break;  // EMPTY_TUPLE
      case 0x85:
      case 0x86:
      case 0x87: {  // TUPLE1..3
        const size_t n = op - 0x84;
        need(n);
        PickleValue* t = make(Kind::kTuple);
        t->items.assign(stack_.end() - static_cast<std::ptrdiff_t>(n), stack_.end());
        stack_.resize(stack_.size() - n);
        push(t);
        break;
      }
      case 't': {  // TUPLE
        PickleValue* t = make(Kind::kTuple);
        t->items = pop_mark();
        push(t);
        break;
      }
      case ']': push(make(Kind::kList)); break;  // EMPTY_LIST
      case 'l': {                                // LIST
        PickleValue* t = make(Kind::kList);
        t->items = pop_mark();
        push(t);
        break;
      }
      case 'a': {  // APPEND
        const PickleValue* v = pop();
        mutable_top(Kind::kList, "APPEND target")->items.push_back(v);
        break;
      }
      case 'e': {  // APPENDS
        const auto vs = pop_mark();
        auto& items = mutable_top(Kind::kList, "APPENDS target")->items;
        items.insert(items.end(), vs.begin(), vs.end());
        break;
      }
      case '}': push(make(Kind::kDict)); break;  // EMPTY_DICT
      case 'd': {                                // DICT
        PickleValue* d = make(Kind::kDict);
        set_items(d, pop_mark());
        push(d);
        break;
      }
      case 's': {  // SETITEM
        need(3);
        const PickleValue* v = pop();
        const PickleValue* k = pop();
        set_items(mutable_top(Kind::kDict, "SETITEM target"), {k, v});
        break;
      }
      case 'u': {  // SETITEMS
        const auto kv = pop_mark();
        set_items(mutable_top(Kind::kDict, "SETITEMS target"), kv);
        break;
      }
      case 'c': {  // GLOBAL "module\nname\n"
        const std::string module = line(), name = line();
        push(global(op, "GLOBAL", module, name));
        break;
      }
      case 0x93: {  // STACK_GLOBAL
        need(2);
        const PickleValue* name = expect(pop(), Kind::kStr, "STACK_GLOBAL name");
        const PickleValue* module = expect(pop(), Kind::kStr, "STACK_GLOBAL module");
        push(global(op, "STACK_GLOBAL", module->s, name->s));
        break;
      }
      case 'Q': {  // BINPERSID
        const PickleValue* pid = pop();
        push(hooks_.persistent_load(tree_, *pid));
        break;
      }
      case 'R': {  // REDUCE
        need(2);
        const PickleValue* args = expect(pop(), Kind::kTuple, "REDUCE arguments");
        const PickleValue* fn = expect(pop(), Kind::kGlobal, "REDUCE callable");
        push(hooks_.reduce(tree_, *fn, *args));
        break;
      }
      case 'b': {  // BUILD
        need(2);
        const PickleValue* state = pop();
        const PickleValue* obj = pop();
        push(hooks_.build(tree_, *obj, *state));
        break;
      }
      case 'q': memo_put(le(1)); break;           // BINPUT
      case 'r': memo_put(le(4)); break;           // LONG_BINPUT
      case 0x94: memo_put(memo_.size()); break;   // MEMOIZE
      case 'h': push(memo_get(le(1))); break;     // BINGET
      case 'j': push(memo_get(le(4))); break;     // LONG_BINGET
      default:
        fail(fmt::format("unsupported pickle opcode 0x{:02x}", op));
    }
    return false;
  }

  uint8_t byte() {
    if (pos_ >= p_.size()) fail("unexpected end of data (the pickle ends without STOP)");
    return p_[pos_++];
  }
  const uint8_t* take(uint64_t n) {
    if (n > p_.size() - pos_)
      fail(fmt::format("unexpected end of data: needs {} bytes, {} left", n, p_.size() - pos_));
    const uint8_t* out = p_.data() + pos_;
    pos_ += static_cast<size_t>(n);
    return out;
  }
  uint64_t le(int n) {
    const uint8_t* b = take(static_cast<uint64_t>(n));
    uint64_t u = 0;
    for (int k = n - 1; k >= 0; --k) u = (u << 8) | b[k];
    return u;
  }
  std::string line() {
    std::string s;
    for (;;) {
      const uint8_t c = byte();
      if (c == '\n') return s;
      if (s.size() >= kMaxPickleGlobalName)
        fail(fmt::format("GLOBAL name longer than {} bytes", kMaxPickleGlobalName));
      s.push_back(static_cast<char>(c));
    }
  }

  PickleValue* make(Kind k) { return tree_.make(k); }
  PickleValue* make_int(Kind k, int64_t i) {
    PickleValue* v = make(k);
    v->i = i;
    return v;
  }
  PickleValue* make_str(uint64_t n) {
    const uint8_t* b = take(n);
    PickleValue* v = make(Kind::kStr);
    v->s.assign(reinterpret_cast<const char*>(b), static_cast<size_t>(n));
    return v;
  }

  void push(const PickleValue* v) { stack_.push_back(v); }
  void need(size_t n) const {
    const size_t floor = marks_.empty() ? 0 : marks_.back();
    if (stack_.size() < floor + n) fail("pickle stack underflow");
  }
  const PickleValue* top() const {
    need(1);
    return stack_.back();
  }
  const PickleValue* pop() {
    need(1);
    const PickleValue* v = stack_.back();
    stack_.pop_back();
    return v;
  }
  std::vector<const PickleValue*> pop_mark() {
    if (marks_.empty()) fail("no MARK on the stack");
    const size_t m = marks_.back();
    marks_.pop_back();
    std::vector<const PickleValue*> out(stack_.begin() + static_cast<std::ptrdiff_t>(m),
                                        stack_.end());
    stack_.resize(m);
    return out;
  }
  const PickleValue* expect(const PickleValue* v, Kind k, const char* what) const {
    if (v->kind != k) {
      PickleValue want;
      want.kind = k;
      fail(fmt::format("{} is a {}, expected a {}", what, pickle_kind_name(*v),
                       pickle_kind_name(want)));
    }
    return v;
  }
  // The containers on the stack are the tree's own values: APPEND/SETITEM fill them in place
  // (a memoized list seen again through BINGET sees the items, as in Python).
  PickleValue* mutable_top(Kind k, const char* what) {
    return const_cast<PickleValue*>(expect(top(), k, what));
  }
  void set_items(PickleValue* d, const std::vector<const PickleValue*>& kv) {
    if (kv.size() % 2) fail("odd number of values for dict items");
    for (size_t i = 0; i < kv.size(); i += 2) {
      bool replaced = false;
      if (kv[i]->kind == Kind::kStr)
        for (auto& [k, v] : d->dict)
          if (k->kind == Kind::kStr && k->s == kv[i]->s) {
            v = kv[i + 1];
            replaced = true;
          }
      if (!replaced) d->dict.emplace_back(kv[i], kv[i + 1]);
    }
  }
  void memo_put(uint64_t id) {
    const PickleValue* v = top();
    auto it = memo_.find(id);
    if (it != memo_.end()) {
      it->second = v;
      return;
    }
    if (memo_.size() >= kMaxPickleValues)
      fail(fmt::format("more than {} memo entries", kMaxPickleValues));
    memo_.emplace(id, v);
  }
  const PickleValue* memo_get(uint64_t id) const {
    const auto it = memo_.find(id);
    if (it == memo_.end()) fail(fmt::format("memo entry {} was never stored", id));
    return it->second;
  }

  const PickleValue* global(uint8_t op, const char* op_name, const std::string& module,
                            const std::string& name) {
    const auto tag = hooks_.resolve_global(module, name);
    if (!tag)
      fail(fmt::format("global '{}.{}' is not allowed (opcode 0x{:02x} {}; {})", module, name, op,
                       op_name, hooks_.refusal_hint()));
    PickleValue* g = make(Kind::kGlobal);
    g->s = module;
    g->name = name;
    g->i = *tag;
    return g;
  }

  const std::vector<uint8_t>& p_;
  PickleHooks& hooks_;
  size_t pos_ = 0, op_pos_ = 0;
  std::vector<const PickleValue*> stack_;
  std::vector<size_t> marks_;
  std::unordered_map<uint64_t, const PickleValue*> memo_;
  PickleTree tree_;
};

PickleTree unpickle(const std::vector<uint8_t>& data, const std::string& what,
                    PickleHooks* hooks) {
  PickleHooks defaults;
  PickleReader reader(data, hooks ? *hooks : defaults);
  try {
    return reader.run();
  } catch (const std::exception& e) {
    throw Error(fmt::format("{} offset {}: {}", what, reader.op_pos(), e.what()));
  }
}

}  // namespace motion

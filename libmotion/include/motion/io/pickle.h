// A restricted pickle reader: one opcode interpreter shared by every loader of Python pickles
// (torch.save's data.pkl, the GloVe word lists of the T2M evaluator).
//
// The core reads the binary opcodes of protocols 2-5 (plus the BINSTRING family of protocol
// 1) into a tree of PickleValue: None, bool, int (up to 64 bits), float, str/bytes, tuple, list
// and dict. It never imports or calls anything itself. Whatever can run code in Python goes
// through PickleHooks, one per use: GLOBAL / STACK_GLOBAL resolution (the allow-list), REDUCE
// (what calling an allowed global builds), BUILD (__setstate__) and BINPERSID (persistent_load).
// The default hooks refuse all four, so a loader allows only what it names.
//
// Failure: every malformed, truncated, refused or oversized input throws motion::Error
// "<what> offset <N>: <reason>", where <what> names the file (given by the caller) and N is the
// byte offset of the opcode being read. A refused global is named: "global 'os.system' is not
// allowed (opcode 0x63 GLOBAL; <hint>)". Exceptions thrown by hooks are re-thrown as
// motion::Error with the same prefix.
//
// Limits against hostile input: at most kMaxPickleValues values (memo entries count among
// them), at most kMaxPickleMarks open MARKs (the nesting of LIST/DICT/TUPLE under
// construction), GLOBAL names of at most kMaxPickleGlobalName bytes, and every length is
// checked against the bytes that remain before anything is allocated.
#pragma once

#include <any>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace motion {

constexpr size_t kMaxPickleValues = 50'000'000;
constexpr size_t kMaxPickleMarks = 10'000;
constexpr size_t kMaxPickleGlobalName = 256;

struct PickleValue {
  enum class Kind { kNone, kBool, kInt, kFloat, kStr, kTuple, kList, kDict, kGlobal, kObject };
  Kind kind = Kind::kNone;
  int64_t i = 0;  // bool, int; for a global, the tag its resolver gave
  double f = 0;   // float
  std::string s;  // str and bytes (raw bytes, UTF-8 for str); for a global, the module
  std::string name;                                          // global: the attribute name
  std::vector<const PickleValue*> items;                     // tuple, list
  std::vector<std::pair<const PickleValue*, const PickleValue*>> dict;  // in insertion order
  std::string type;  // object: what a hook built ("storage", "tensor"), for messages
  std::any object;   // object: the hook's payload

  bool is(Kind k) const { return kind == k; }
  // The value of the str key `key` in a dict, or nullptr.
  const PickleValue* find(const std::string& key) const;
};

// "None", "int", "str", ..., "global", or an object's type.
std::string pickle_kind_name(const PickleValue& v);

// Owns every value of one unpickled stream; values point into it and live as long as it does.
class PickleTree {
 public:
  PickleTree();
  ~PickleTree();
  PickleTree(PickleTree&&) noexcept;
  PickleTree& operator=(PickleTree&&) noexcept;

  // A new value owned by the tree (for hooks). Throws once kMaxPickleValues are made.
  PickleValue* make(PickleValue::Kind kind);
  PickleValue* make_object(std::string type, std::any payload);
  const PickleValue& root() const { return *root_; }

 private:
  friend class PickleReader;
  std::vector<std::unique_ptr<PickleValue>> arena_;
  const PickleValue* root_ = nullptr;
};

// Per-use policy. Hooks signal refusal or bad arguments by throwing (any std::exception); the
// core adds the file and the offset.
class PickleHooks {
 public:
  virtual ~PickleHooks() = default;
  // GLOBAL / STACK_GLOBAL module.name: a tag (stored in the global value's `i`) to allow it,
  // nullopt to refuse. Default: refuse everything.
  virtual std::optional<int64_t> resolve_global(const std::string& module,
                                                const std::string& name);
  // Appended to the refusal of a global: what this loader accepts.
  virtual std::string refusal_hint() const { return "no globals are allowed"; }
  // REDUCE: `callable` is an allowed global, `args` a tuple. Default: throws.
  virtual const PickleValue* reduce(PickleTree& tree, const PickleValue& callable,
                                    const PickleValue& args);
  // BUILD: obj.__setstate__(state); returns the object that replaces obj on the stack.
  // Default: throws.
  virtual const PickleValue* build(PickleTree& tree, const PickleValue& obj,
                                   const PickleValue& state);
  // BINPERSID: persistent_load(pid). Default: throws.
  virtual const PickleValue* persistent_load(PickleTree& tree, const PickleValue& pid);
};

// Unpickles `data` (one pickle, up to its STOP; trailing bytes are ignored as Python does).
// `what` names the source in errors ("'glove/our_vab_words.pkl'"). Null hooks = the defaults.
PickleTree unpickle(const std::vector<uint8_t>& data, const std::string& what,
                    PickleHooks* hooks = nullptr);

}  // namespace motion

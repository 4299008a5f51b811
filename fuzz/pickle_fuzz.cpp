// libFuzzer target for the restricted pickle core: any input either unpickles or throws
// motion::Error, with hooks that allow one global and build objects from REDUCE, BUILD and
// persistent ids, so those paths are reached too. What unpickles is walked to the leaves.
#include <cstddef>
#include <cstdint>
#include <unordered_set>
#include <vector>

#include "motion/core/error.h"
#include "motion/io/pickle.h"

namespace {

class FuzzHooks : public motion::PickleHooks {
 public:
  std::optional<int64_t> resolve_global(const std::string& module,
                                        const std::string& name) override {
    if (module == "collections" && name == "OrderedDict") return 0;
    return std::nullopt;
  }
  const motion::PickleValue* reduce(motion::PickleTree& tree, const motion::PickleValue&,
                                    const motion::PickleValue& args) override {
    if (!args.items.empty()) throw motion::Error("OrderedDict called with arguments");
    return tree.make(motion::PickleValue::Kind::kDict);
  }
  const motion::PickleValue* build(motion::PickleTree&, const motion::PickleValue& obj,
                                   const motion::PickleValue&) override {
    return &obj;
  }
  const motion::PickleValue* persistent_load(motion::PickleTree& tree,
                                             const motion::PickleValue& pid) override {
    return tree.make_object("pid", static_cast<int64_t>(pid.items.size()));
  }
};

// Iterative, and each value once: memoized containers may be shared or contain themselves.
size_t walk(const motion::PickleValue* root) {
  std::vector<const motion::PickleValue*> todo{root};
  std::unordered_set<const motion::PickleValue*> seen;
  size_t n = 0;
  while (!todo.empty()) {
    const motion::PickleValue* v = todo.back();
    todo.pop_back();
    if (!seen.insert(v).second) continue;
    n += motion::pickle_kind_name(*v).size() + v->s.size();
    for (const auto* x : v->items) todo.push_back(x);
    for (const auto& [k, x] : v->dict) {
      todo.push_back(k);
      todo.push_back(x);
    }
  }
  return n;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::vector<uint8_t> bytes(data, data + size);
  for (int with_hooks = 0; with_hooks < 2; ++with_hooks) {
    FuzzHooks hooks;
    try {
      const auto tree = motion::unpickle(bytes, "fuzz", with_hooks ? &hooks : nullptr);
      (void)walk(&tree.root());
    } catch (const motion::Error&) {
    }
  }
  return 0;
}

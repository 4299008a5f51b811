#include "motion/io/pickle.h"

#include <catch2/catch.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "motion/core/error.h"

using namespace motion;
using Catch::Matchers::Contains;

namespace {

// Literals hold NUL bytes, so their length is taken from the array, not from strlen.
template <size_t N>
std::vector<uint8_t> bytes(const char (&s)[N]) {
  return {s, s + N - 1};
}
std::vector<uint8_t> bytes(const std::string& s) { return {s.begin(), s.end()}; }

// Allows collections.OrderedDict; REDUCE of it gives a dict, a persistent id gives an object.
class DictHooks : public PickleHooks {
 public:
  std::optional<int64_t> resolve_global(const std::string& module,
                                        const std::string& name) override {
    if (module == "collections" && name == "OrderedDict") return 7;
    return std::nullopt;
  }
  std::string refusal_hint() const override { return "only OrderedDict"; }
  const PickleValue* reduce(PickleTree& tree, const PickleValue& fn,
                            const PickleValue& args) override {
    CHECK(fn.i == 7);
    if (!args.items.empty()) throw std::runtime_error("OrderedDict called with arguments");
    return tree.make(PickleValue::Kind::kDict);
  }
  const PickleValue* persistent_load(PickleTree& tree, const PickleValue& pid) override {
    return tree.make_object("thing", pid.s);
  }
};

}  // namespace

TEST_CASE("pickle core reads lists, dicts, ints and strings", "[pickle]") {
  // pickle.dumps({'a': [1, -3, 70000, 2**40], 'b': 'xy'}, protocol=4), by hand.
  const auto tree = unpickle(bytes("\x80\x04\x95\x00\x00\x00\x00\x00\x00\x00\x00"
                                   "}\x94(\x8c\x01" "a\x94]\x94(K\x01J\xfd\xff\xff\xffJ\x70\x11"
                                   "\x01\x00\x8a\x06\x00\x00\x00\x00\x00\x01" "e\x8c\x01" "b"
                                   "\x8c\x02xyu."),
                             "'mem'");
  const PickleValue& root = tree.root();
  REQUIRE(root.is(PickleValue::Kind::kDict));
  const PickleValue* a = root.find("a");
  REQUIRE(a);
  REQUIRE(a->items.size() == 4);
  CHECK(a->items[0]->i == 1);
  CHECK(a->items[1]->i == -3);
  CHECK(a->items[2]->i == 70000);
  CHECK(a->items[3]->i == (int64_t{1} << 40));
  CHECK(root.find("b")->s == "xy");
  CHECK(root.find("c") == nullptr);
}

TEST_CASE("pickle core refuses globals and calls the default hooks do not allow", "[pickle]") {
  CHECK_THROWS_WITH(unpickle(bytes("\x80\x02" "cos\nsystem\n."), "'evil.pkl'"),
                    Contains("'evil.pkl' offset 2: global 'os.system' is not allowed (opcode "
                             "0x63 GLOBAL; no globals are allowed)"));
  // STACK_GLOBAL names the global the same way.
  CHECK_THROWS_WITH(
      unpickle(bytes("\x80\x04\x8c\x08" "builtins\x8c\x04" "eval\x93."), "'s.pkl'"),
      Contains("offset 18: global 'builtins.eval' is not allowed (opcode 0x93 STACK_GLOBAL"));
  DictHooks hooks;
  CHECK_THROWS_WITH(unpickle(bytes("\x80\x02" "cos\nsystem\n."), "'evil.pkl'", &hooks),
                    Contains("global 'os.system' is not allowed") && Contains("only OrderedDict"));
  // An allowed global: REDUCE goes to the hook, and a hook's exception gets file and offset.
  const auto t = unpickle(bytes("\x80\x02" "ccollections\nOrderedDict\n)R."), "'ok.pkl'", &hooks);
  CHECK(t.root().is(PickleValue::Kind::kDict));
  CHECK_THROWS_WITH(
      unpickle(bytes("\x80\x02" "ccollections\nOrderedDict\nK\x01\x85R."), "'x.pkl'", &hooks),
      Contains("'x.pkl' offset 30: OrderedDict called with arguments"));
  // The defaults refuse REDUCE, BUILD and persistent ids even of allowed values.
  CHECK_THROWS_WITH(unpickle(bytes("\x80\x02}}b."), "'b.pkl'"),
                    Contains("offset 4: BUILD on a dict is not allowed"));
  CHECK_THROWS_WITH(unpickle(bytes("\x80\x02X\x01\x00\x00\x00kQ."), "'q.pkl'"),
                    Contains("persistent ids (BINPERSID) are not allowed"));
  const auto obj = unpickle(bytes("\x80\x02X\x01\x00\x00\x00kQ."), "'q.pkl'", &hooks);
  CHECK(pickle_kind_name(obj.root()) == "thing");
}

TEST_CASE("pickle core rejects malformed and oversized input", "[pickle]") {
  CHECK_THROWS_WITH(unpickle(bytes("\x80\x04X\x10\x00\x00\x00" "ab"), "'t.pkl'"),
                    Contains("'t.pkl' offset 2: unexpected end of data: needs 16 bytes, 2 left"));
  CHECK_THROWS_WITH(unpickle(bytes("\x80\x04\x8d\xff\xff\xff\xff\xff\xff\xff\x7f."), "'h'"),
                    Contains("unexpected end of data"));
  CHECK_THROWS_WITH(unpickle(bytes("\x80\x02K\x01"), "'e'"), Contains("without STOP"));
  CHECK_THROWS_WITH(unpickle(bytes("\x80\x02h\x05."), "'m'"),
                    Contains("memo entry 5 was never stored"));
  CHECK_THROWS_WITH(unpickle(bytes("\x80\x02K\x01K\x02."), "'s'"),
                    Contains("STOP with 2 values on the stack"));
  CHECK_THROWS_WITH(unpickle(bytes("\x80\x02" "a."), "'u'"), Contains("stack underflow"));
  CHECK_THROWS_WITH(unpickle(bytes("\x80\x02\xff."), "'o'"),
                    Contains("unsupported pickle opcode 0xff"));
  CHECK_THROWS_WITH(unpickle(bytes("\x80\x09."), "'p'"), Contains("unsupported pickle protocol 9"));
  CHECK_THROWS_WITH(unpickle(bytes("\x80\x02" + std::string(kMaxPickleMarks + 1, '(')), "'n'"),
                    Contains("more than 10000 nested MARKs"));
  CHECK_THROWS_WITH(unpickle(bytes("\x80\x02" "c" + std::string(300, 'x') + "\nx\n."), "'g'"),
                    Contains("GLOBAL name longer than 256 bytes"));
  // A list appended to itself through the memo is a cycle, not a crash.
  const auto cyc = unpickle(bytes("\x80\x02]q\x00h\x00" "a."), "'c'");
  REQUIRE(cyc.root().items.size() == 1);
  CHECK(cyc.root().items[0] == &cyc.root());
}

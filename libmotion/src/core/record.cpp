#include "motion/core/record.h"

#include <fmt/format.h>

#include "motion/core/error.h"

namespace motion {

const char* record_kind_name(RecordKind k) {
  switch (k) {
    case RecordKind::kJoints: return "joints";
    case RecordKind::kFeatures: return "features";
    case RecordKind::kTokens: return "tokens";
    case RecordKind::kParts: return "parts";
  }
  return "unknown";
}

RecordKind parse_record_kind(const std::string& name) {
  for (auto k : {RecordKind::kJoints, RecordKind::kFeatures, RecordKind::kTokens, RecordKind::kParts})
    if (name == record_kind_name(k)) return k;
  throw Error(fmt::format("unknown record kind '{}' (expected joints, features, tokens or parts)", name));
}

FloatArray Record::floats() const {
  if (payload.dtype != DType::kF32 && payload.dtype != DType::kF64 && payload.dtype != DType::kF16)
    throw Error(fmt::format("record '{}': expected a float payload, got {}", name,
                            dtype_name(payload.dtype)));
  return payload.to<float>();
}

Array<int32_t> Record::ints() const {
  switch (payload.dtype) {
    case DType::kF16: case DType::kF32: case DType::kF64: case DType::kBool:
      throw Error(fmt::format("record '{}': expected an integer payload, got {}", name,
                              dtype_name(payload.dtype)));
    default: break;
  }
  return payload.to<int32_t>();
}

Record Record::joints(std::string name, const FloatArray& j) {
  Record r;
  r.kind = RecordKind::kJoints;
  r.name = std::move(name);
  r.payload = make_npy(j);
  return r;
}

Record Record::features(std::string name, const FloatArray& f) {
  Record r;
  r.kind = RecordKind::kFeatures;
  r.name = std::move(name);
  r.payload = make_npy(f);
  return r;
}

Record Record::tokens(std::string name, const Array<int32_t>& t) {
  Record r;
  r.kind = RecordKind::kTokens;
  r.name = std::move(name);
  r.payload = make_npy(t);
  return r;
}

std::vector<EditRange> record_edits(const Record& r) {
  std::vector<EditRange> out;
  auto it = r.meta.find("edits");
  if (it == r.meta.end()) return out;
  const auto bad = [&](const std::string& why) {
    return Error(fmt::format("record '{}': bad meta \"edits\": {}", r.name, why));
  };
  if (!it->is_array()) throw bad("expected an array");
  for (const auto& e : *it) {
    if (!e.is_object() || !e.contains("frames")) throw bad("entries need \"frames\": [begin, end]");
    const auto& f = e["frames"];
    if (!f.is_array() || f.size() != 2 || !f[0].is_number_integer() || !f[1].is_number_integer())
      throw bad(fmt::format("\"frames\" must be [begin, end] integers, got {}", f.dump()));
    EditRange er;
    er.begin = f[0].get<int64_t>();
    er.end = f[1].get<int64_t>();
    if (er.begin < 0 || er.end < er.begin)
      throw bad(fmt::format("frame range [{}, {}) is empty or negative", er.begin, er.end));
    if (e.contains("parts")) {
      if (!e["parts"].is_array()) throw bad("\"parts\" must be an array of part names");
      for (const auto& p : e["parts"]) {
        if (!p.is_string()) throw bad("\"parts\" must be an array of part names");
        er.parts.push_back(p.get<std::string>());
      }
    }
    out.push_back(std::move(er));
  }
  return out;
}

void add_record_edit(Record& r, const EditRange& e) {
  if (e.begin < 0 || e.end < e.begin)
    throw Error(fmt::format("record '{}': bad edit range [{}, {})", r.name, e.begin, e.end));
  if (!r.meta.is_object()) r.meta = nlohmann::json::object();
  auto& edits = r.meta["edits"];
  if (!edits.is_array()) edits = nlohmann::json::array();
  edits.push_back({{"frames", {e.begin, e.end}}, {"parts", e.parts}});
}

}  // namespace motion

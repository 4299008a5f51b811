// A record: one motion clip as bipo-motion's tools pass it along (joints, features, tokens or
// parts), with its name, fps, captions and open JSON metadata (model hash, seed, edited frame
// ranges, ...). motion/stream/record_stream.h writes and reads records as a byte stream.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "motion/core/array.h"

namespace motion {

enum class RecordKind : uint8_t {
  kJoints = 1,    // float32 [T, J, 3]
  kFeatures = 2,  // float32 [T, D], unnormalized unless meta["normalized"] == true
  kTokens = 3,    // int32 [n_parts, L]; meta: "tokenizer" (hash), "n_frames" (original length)
  kParts = 4,     // float32 [T, sum D_p] six parts concatenated in part order
};
const char* record_kind_name(RecordKind k);             // "joints", "features", ...
RecordKind parse_record_kind(const std::string& name);  // throws motion::Error

struct Record {
  RecordKind kind = RecordKind::kFeatures;
  std::string name;                   // clip id, e.g. "000021"
  double fps = 20.0;
  std::vector<std::string> captions;  // plain sentences (the HumanML3D caption field)
  nlohmann::json meta = nlohmann::json::object();
  NpyArray payload;                   // dtype + shape + little-endian bytes

  // Typed access; throws motion::Error naming the record when the dtype does not match.
  FloatArray floats() const;
  Array<int32_t> ints() const;
  static Record joints(std::string name, const FloatArray& j);
  static Record features(std::string name, const FloatArray& f);
  static Record tokens(std::string name, const Array<int32_t>& t);
};

// Edited frame ranges that tools store in meta["edits"]: [{"frames": [a, b], "parts": [...]}]
// (half-open frame ranges; parts empty = all parts).
struct EditRange {
  int64_t begin = 0, end = 0;
  std::vector<std::string> parts;
};
std::vector<EditRange> record_edits(const Record& r);
void add_record_edit(Record& r, const EditRange& e);

}  // namespace motion

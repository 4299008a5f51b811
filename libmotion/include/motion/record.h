// The record stream: bipo-motion's self-describing, versioned binary format for pipes.
// The byte layout is documented in docs/record-stream.md.
//
// A stream is a sequence of records. Each record has a kind, a payload array (dtype + shape),
// a name, an fps, captions and open JSON metadata (model hash, seed, edited frame ranges, ...).
#pragma once

#include <cstdint>
#include <iosfwd>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "motion/array.h"
#include "motion/npy.h"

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

// The newest record stream version this build writes; readers accept 1..kRecordStreamVersion.
// Version numbers are append-only; tests/data/versioning/ keeps one stream per version.
constexpr uint32_t kRecordStreamVersion = 1;

// Writes records to a binary stream. The stream header is written before the first record;
// finish() writes the end marker, without which readers report the stream as cut short.
class RecordWriter {
 public:
  explicit RecordWriter(std::ostream& out);
  ~RecordWriter();
  // Throws motion::Error when the payload size does not match its shape/dtype or fps <= 0.
  void write(const Record& r);
  void finish();  // writes the end marker and flushes; no write() after it
  void flush();
  int64_t n_written() const { return n_written_; }

 private:
  void write_stream_header();
  std::ostream& out_;
  bool header_written_ = false;
  bool finished_ = false;
  int64_t n_written_ = 0;
};

// Reads records from a binary stream. `what` names the source ("<stdin>", a path) in errors,
// which also give the record index and name: "'x.bipo': record 3 ('000021'): truncated
// payload: expected 1200 bytes, got 17".
// Records are numbered from 0 across concatenated streams (`cat a.bipo b.bipo` is one stream).
// next() returns std::nullopt at a clean end (after an end marker) and throws motion::Error on
// anything else: bad magic, unknown version, checksum mismatch, truncation, a bad JSON header.
class RecordReader {
 public:
  RecordReader(std::istream& in, std::string what);
  std::optional<Record> next();
  int64_t index() const { return index_; }  // index of the next record
  int version() const { return version_; }  // version of the current stream (0 before reading)

 private:
  void read_stream_header(const uint8_t* magic_already, size_t n_already);
  std::string where(const std::string& name) const;
  std::istream& in_;
  std::string what_;
  int64_t index_ = 0;
  int64_t stream_first_ = 0;
  int version_ = 0;
  bool header_read_ = false;
  bool ended_ = false;
};

// In-memory helpers (tests, fuzzing): a whole stream with its end marker, and its records.
std::vector<uint8_t> encode_record_stream(const std::vector<Record>& records);
std::vector<Record> decode_record_stream(const uint8_t* data, size_t size, const std::string& what);

// Converts a parsed .npy to a record: float [T, J, 3] -> joints, float [T, D] -> features,
// integer [P, L] -> tokens (float payloads become float32, integer ones int32). `what` names
// the source in errors: "'x.npy': expected joints [T, J, 3] or features [T, D], got (5,)".
Record record_from_npy(const NpyArray& a, std::string name, const std::string& what);

// True when the bytes start with the stream magic.
bool is_record_stream(const uint8_t* data, size_t size);

// Opens any input an app accepts and yields records: a .npy file (kind from shape: [T, J, 3]
// joints, [T, D] features), a HumanML3D-layout dataset folder (features of every clip of
// the split, with captions), a record-stream file, or "-" (stdin: stream or .npy image).
// A .npy inside a dataset's new_joint_vecs/ or new_joints/ picks up captions from ../texts/.
// Errors name the source (and the record index and name for streams).
class RecordSource {
 public:
  // `dataset_kind` picks what a dataset folder yields: kFeatures (new_joint_vecs/) or kJoints
  // (new_joints/).
  explicit RecordSource(const std::string& path, const std::string& split = "all",
                        RecordKind dataset_kind = RecordKind::kFeatures);
  ~RecordSource();
  std::optional<Record> next();
  const std::string& what() const { return what_; }
  // Records this source will yield when known up front (.npy: 1, dataset: its ids), else -1.
  int64_t n_known() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::string what_;
};

// Writes records to "-" (stdout stream), a stream file, or a .npy (exactly one record) chosen by
// the extension. File outputs are atomic: nothing is left at `path` unless close() succeeds.
class RecordSink {
 public:
  explicit RecordSink(const std::string& path);
  ~RecordSink();
  void write(const Record& r);
  void close();  // commits the file; throws on error (a .npy output with no record included)
  int64_t n_written() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace motion

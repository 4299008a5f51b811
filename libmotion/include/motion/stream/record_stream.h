// The record stream: bipo-motion's self-describing, versioned binary format for pipes.
// The byte layout is documented in docs/record-stream.md.
//
// A stream is a sequence of records (motion/core/record.h), each with a kind, a payload array
// (dtype + shape), a name, an fps, captions and open JSON metadata.
#pragma once

#include <cstdint>
#include <iosfwd>
#include <optional>
#include <string>
#include <vector>

#include "motion/core/record.h"
#include "motion/io/npy.h"

namespace motion {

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
  uint64_t offset_ = 0;        // bytes consumed from the input
  uint64_t record_start_ = 0;  // the byte offset of the record being read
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

}  // namespace motion

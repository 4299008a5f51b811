#include "motion/stream/record_source.h"
#include "motion/stream/record_stream.h"

#include <catch2/catch.hpp>
#include <fmt/format.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include <sys/stat.h>

#include "motion/core/error.h"
#include "motion/io/file.h"
#include "test_data.h"

using namespace motion;
using Catch::Matchers::Contains;
using Catch::Matchers::Equals;

namespace {

// The content of tests/data/versioning/record_stream_v1.bipo. Never change it: the file is
// the proof that version 1 streams stay readable.
std::vector<Record> golden_v1_records() {
  FloatArray j({3, 2, 3});
  for (int i = 0; i < 18; ++i) j.data[i] = 0.5f * i - 1.0f;
  Record a = Record::joints("walk_a", j);
  a.captions = {"a person walks to the left.", "someone steps forward"};
  a.meta = {{"seed", 7}, {"model", "test"}};
  add_record_edit(a, {1, 2, {"L_Arm"}});

  Record b = Record::tokens("tok", Array<int32_t>({2, 3}, {0, 511, 3, -1, 7, 8}));
  b.meta = {{"n_frames", 12}};

  FloatArray f({2, 4}, {0.f, 1.f, -2.5f, 3e-7f, 4.f, 5.f, 6.f, 7.f});
  Record c = Record::features("", f);
  c.fps = 12.5;
  return {a, b, c};
}

void check_equal(const Record& x, const Record& y) {
  CHECK(x.kind == y.kind);
  CHECK(x.name == y.name);
  CHECK(x.fps == y.fps);
  CHECK(x.captions == y.captions);
  CHECK(x.meta == y.meta);
  CHECK(x.payload.dtype == y.payload.dtype);
  CHECK(x.payload.shape == y.payload.shape);
  CHECK(x.payload.bytes == y.payload.bytes);
}

std::string read_error(const std::vector<uint8_t>& bytes, const std::string& what = "'x.bipo'") {
  try {
    decode_record_stream(bytes.data(), bytes.size(), what);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

void put_u32(std::vector<uint8_t>& b, size_t off, uint32_t v) {
  for (int i = 0; i < 4; ++i) b[off + i] = static_cast<uint8_t>(v >> (8 * i));
}

}  // namespace

TEST_CASE("record stream round trip keeps every field", "[record]") {
  const auto recs = golden_v1_records();
  const auto bytes = encode_record_stream(recs);
  REQUIRE(is_record_stream(bytes.data(), bytes.size()));
  const auto back = decode_record_stream(bytes.data(), bytes.size(), "mem");
  REQUIRE(back.size() == recs.size());
  for (size_t i = 0; i < recs.size(); ++i) check_equal(back[i], recs[i]);
  CHECK(back[0].floats().data == recs[0].floats().data);
  CHECK(back[1].ints().data == std::vector<int32_t>{0, 511, 3, -1, 7, 8});
  const auto edits = record_edits(back[0]);
  REQUIRE(edits.size() == 1);
  CHECK(edits[0].begin == 1);
  CHECK(edits[0].end == 2);
  CHECK(edits[0].parts == std::vector<std::string>{"L_Arm"});
}

TEST_CASE("record stream with no records is valid", "[record]") {
  const auto bytes = encode_record_stream({});
  CHECK(bytes.size() == 16 + 24);
  CHECK(decode_record_stream(bytes.data(), bytes.size(), "mem").empty());
}

TEST_CASE("concatenated record streams read as one", "[record]") {
  const auto recs = golden_v1_records();
  auto a = encode_record_stream({recs[0]});
  const auto b = encode_record_stream({recs[1], recs[2]});
  a.insert(a.end(), b.begin(), b.end());
  const auto back = decode_record_stream(a.data(), a.size(), "mem");
  REQUIRE(back.size() == 3);
  check_equal(back[2], recs[2]);
}

TEST_CASE("record stream version 1 file stays readable", "[record][versioning]") {
  const std::string path = bipo_test::source_dir() + "/tests/data/versioning/record_stream_v1.bipo";
  const auto bytes = read_file(path);
  const auto recs = decode_record_stream(bytes.data(), bytes.size(), path);
  const auto want = golden_v1_records();
  REQUIRE(recs.size() == want.size());
  for (size_t i = 0; i < want.size(); ++i) check_equal(recs[i], want[i]);
  // The current writer still writes version 1 byte for byte.
  if (kRecordStreamVersion == 1) CHECK(encode_record_stream(want) == bytes);
}

// Regenerates the golden file: motion_tests "[.generate]" (only when adding a version).
TEST_CASE("generate record stream version files", "[.generate]") {
  const std::string dir = bipo_test::source_dir() + "/tests/data/versioning";
  std::filesystem::create_directories(dir);
  const auto bytes = encode_record_stream(golden_v1_records());
  write_file_atomic(dir + "/record_stream_v1.bipo", bytes.data(), bytes.size());
}

TEST_CASE("record stream rejects unknown versions", "[record][versioning]") {
  auto bytes = encode_record_stream(golden_v1_records());
  put_u32(bytes, 8, 2);
  CHECK_THAT(read_error(bytes), Equals("'x.bipo': Unsupported record stream version 2."));
  put_u32(bytes, 8, 0);
  CHECK_THAT(read_error(bytes), Equals("'x.bipo': Unsupported record stream version 0."));
}

TEST_CASE("record stream detects truncation at every byte", "[record]") {
  const auto full = encode_record_stream(golden_v1_records());
  for (size_t n = 0; n < full.size(); ++n) {
    std::vector<uint8_t> cut(full.begin(), full.begin() + n);
    INFO("cut at " << n);
    CHECK_FALSE(read_error(cut).empty());
  }
  // The message names the record, gives expected vs actual, and the byte where the record starts:
  // the stream of the records before it, less its 24-byte end marker.
  std::vector<uint8_t> cut(full.begin(), full.end() - 24 - 10);
  auto before = golden_v1_records();
  before.pop_back();
  CHECK_THAT(read_error(cut), Equals(fmt::format("'x.bipo': record 2: truncated payload: expected 32 bytes, got 22 "
                                                 "(the record starts at byte {} of the input)",
                                                 encode_record_stream(before).size() - 24)));
  std::vector<uint8_t> no_end(full.begin(), full.end() - 24);
  CHECK_THAT(read_error(no_end), Contains("stream ends after 3 records without its end marker"));
}

TEST_CASE("record stream detects corruption with checksums", "[record]") {
  const auto full = encode_record_stream(golden_v1_records());
  // Flipping any single bit is caught (magic, lengths, JSON, payload, checksums, end marker).
  for (size_t i = 0; i < full.size(); ++i) {
    auto bad = full;
    bad[i] ^= 0x10;
    INFO("byte " << i);
    CHECK_FALSE(read_error(bad).empty());
  }
  auto bad = full;
  bad[full.size() - 24 - 1] ^= 1;  // last payload byte of record 2
  CHECK_THAT(read_error(bad), Contains("'x.bipo': record 2: payload checksum mismatch: expected "));
}

TEST_CASE("record stream errors name the record", "[record]") {
  Record r = Record::features("000021", FloatArray({2, 3}));
  auto bytes = encode_record_stream({Record::features("first", FloatArray({1, 1})), r});
  bytes.resize(bytes.size() - 24 - 1);
  const size_t start = encode_record_stream({Record::features("first", FloatArray({1, 1}))}).size() - 24;
  CHECK_THAT(read_error(bytes),
             Equals(fmt::format("'x.bipo': record 1 ('000021'): truncated payload: expected 24 bytes, got 23 "
                                "(the record starts at byte {} of the input)", start)));
  CHECK_THAT(read_error({}), Equals("'x.bipo': empty input, expected a record stream"));
  const std::vector<uint8_t> npy = {0x93, 'N', 'U', 'M', 'P', 'Y', 1, 0, 0, 0, 0, 0, 0, 0, 0, 0};
  CHECK_THAT(read_error(npy), Contains("this is a .npy file, not a record stream"));
}

TEST_CASE("record writer validates records", "[record]") {
  std::ostringstream out;
  RecordWriter w(out);
  Record r = Record::features("x", FloatArray({2, 2}));
  r.payload.bytes.pop_back();
  CHECK_THROWS_WITH(w.write(r), "record 'x': payload of shape (2, 2) float32 needs 16 bytes, has 15");
  Record s = Record::features("y", FloatArray({1, 1}));
  s.fps = 0;
  CHECK_THROWS_WITH(w.write(s), "record 'y': fps must be positive, got 0");
}

TEST_CASE("record kinds parse by name", "[record]") {
  for (auto k : {RecordKind::kJoints, RecordKind::kFeatures, RecordKind::kTokens, RecordKind::kParts})
    CHECK(parse_record_kind(record_kind_name(k)) == k);
  CHECK_THROWS_WITH(parse_record_kind("audio"),
                    "unknown record kind 'audio' (expected joints, features, tokens or parts)");
}

TEST_CASE("record typed access checks the dtype", "[record]") {
  const Record t = Record::tokens("t", Array<int32_t>({1, 2}, {1, 2}));
  CHECK_THROWS_WITH(t.floats(), "record 't': expected a float payload, got int32");
  const Record f = Record::features("f", FloatArray({1, 1}));
  CHECK_THROWS_WITH(f.ints(), "record 'f': expected an integer payload, got float32");
}

TEST_CASE("bad edit metadata is reported", "[record]") {
  Record r = Record::features("e", FloatArray({1, 1}));
  r.meta["edits"] = {{{"frames", {5, 2}}}};
  CHECK_THROWS_WITH(record_edits(r), "record 'e': bad meta \"edits\": frame range [5, 2) is empty or negative");
}

TEST_CASE("record from npy picks the kind by shape", "[record]") {
  CHECK(record_from_npy(make_npy(FloatArray({4, 22, 3})), "a", "m").kind == RecordKind::kJoints);
  CHECK(record_from_npy(make_npy(FloatArray({4, 263})), "a", "m").kind == RecordKind::kFeatures);
  const auto tok = record_from_npy(make_npy(IntArray({6, 4})), "a", "m");
  CHECK(tok.kind == RecordKind::kTokens);
  CHECK(tok.payload.dtype == DType::kI32);
  const auto d = record_from_npy(make_npy(DoubleArray({2, 5})), "a", "m");
  CHECK(d.payload.dtype == DType::kF32);
  CHECK_THROWS_WITH(record_from_npy(make_npy(FloatArray({5})), "a", "'x.npy'"),
                    "'x.npy': expected joints [T, J, 3] or features [T, D] (float) or tokens [P, L] "
                    "(integer), got (5,) float32");
}

TEST_CASE("record sink and source round trip through files", "[record]") {
  const std::string dir = bipo_test::temp_dir("record_sink");
  const auto recs = golden_v1_records();
  {
    RecordSink sink(dir + "/out.bipo");
    for (const auto& r : recs) sink.write(r);
    CHECK_FALSE(std::filesystem::exists(dir + "/out.bipo"));  // not before close()
    sink.close();
  }
  RecordSource src(dir + "/out.bipo");
  for (const auto& want : recs) {
    auto r = src.next();
    REQUIRE(r);
    check_equal(*r, want);
  }
  CHECK_FALSE(src.next());

  // .npy output: exactly one record.
  {
    RecordSink one(dir + "/one.npy");
    one.write(recs[0]);
    CHECK_THROWS_WITH(one.write(recs[1]), Contains("a .npy output holds exactly one record"));
  }
  CHECK_FALSE(std::filesystem::exists(dir + "/one.npy"));
  {
    RecordSink none(dir + "/none.npy");
    CHECK_THROWS_WITH(none.close(), Contains("no record to write"));
  }
  CHECK_FALSE(std::filesystem::exists(dir + "/none.npy"));
  {
    RecordSink one(dir + "/one.npy");
    one.write(recs[0]);
    one.close();
  }
  RecordSource npy(dir + "/one.npy");
  auto r = npy.next();
  REQUIRE(r);
  CHECK(r->name == "one");
  CHECK(r->kind == RecordKind::kJoints);
  CHECK(r->payload.bytes == recs[0].payload.bytes);
  CHECK_FALSE(npy.next());

  // An abandoned sink leaves nothing behind.
  {
    RecordSink sink(dir + "/abandoned.bipo");
    sink.write(recs[0]);
  }
  CHECK_FALSE(std::filesystem::exists(dir + "/abandoned.bipo"));
  for (const auto& e : std::filesystem::directory_iterator(dir))
    CHECK_THAT(e.path().filename().string(), !Contains(".tmp."));
}

TEST_CASE("record source reports bad paths", "[record]") {
  const std::string dir = bipo_test::temp_dir("record_source");
  CHECK_THROWS_WITH(RecordSource(dir + "/nope.npy"), "'" + dir + "/nope.npy': no such file");
  CHECK_THROWS_WITH(RecordSource(dir), "'" + dir + "': is a folder but not a dataset (no new_joint_vecs/ inside)");
  { std::ofstream(dir + "/x.txt") << "hello"; }
  CHECK_THROWS_WITH(RecordSource(dir + "/x.txt"),
                    "'" + dir + "/x.txt': not a .npy file, a record stream or a dataset folder");
}

TEST_CASE("record source reads a dataset folder", "[record][data]") {
  const std::string root = bipo_test::data_path("humanml3d-samples");
  RecordSource src(root, "train");
  std::vector<std::string> names;
  while (auto r = src.next()) {
    CHECK(r->kind == RecordKind::kFeatures);
    CHECK(r->payload.shape.size() == 2);
    CHECK(r->payload.shape[1] == 263);
    CHECK(r->fps == 20.0);
    names.push_back(r->name);
  }
  CHECK(names == std::vector<std::string>{"012314", "M010655"});  // train.txt order
}

TEST_CASE("record source reads a FIFO like a file", "[record]") {
  const std::string path = bipo_test::temp_dir("record_fifo") + "/stream.fifo";
  REQUIRE(mkfifo(path.c_str(), 0600) == 0);
  const auto bytes = encode_record_stream(golden_v1_records());
  std::thread writer([&] {
    std::ofstream out(path, std::ios::binary);
    out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  });
  RecordSource src(path);
  int n = 0;
  while (src.next()) ++n;
  writer.join();
  CHECK(n == 3);
}

#include "bipo/safetensors_header.h"

#include <catch2/catch.hpp>
#include <cstring>
#include <string>
#include <vector>

#include "bipo/error.h"

using bipo::parse_safetensors_header;
using Catch::Contains;

namespace {

// u64 header length + the JSON + the data section.
std::vector<uint8_t> image(const std::string& json, size_t n_data = 0) {
  std::vector<uint8_t> b(8);
  const uint64_t n = json.size();
  for (int i = 0; i < 8; ++i) b[i] = static_cast<uint8_t>(n >> (8 * i));
  b.insert(b.end(), json.begin(), json.end());
  b.resize(b.size() + n_data, 0);
  return b;
}

bipo::SafetensorsHeader parse(const std::vector<uint8_t>& b) {
  return parse_safetensors_header(b.data(), b.size(), "'x.safetensors'");
}

}  // namespace

TEST_CASE("safetensors header: tensors, absolute ranges and metadata", "[safetensors]") {
  const std::string json =
      R"({"__metadata__":{"format":"bipo-tokenizer","n":3},"b":{"dtype":"I64","shape":[2],)"
      R"("data_offsets":[8,24]},"a":{"dtype":"F32","shape":[2,1],"data_offsets":[0,8]},)"
      R"("e":{"dtype":"BF16","shape":[0,4],"data_offsets":[24,24]}})";
  const auto h = parse(image(json, 24));
  REQUIRE(h.tensors.size() == 3);
  CHECK(h.tensors[0].name == "a");
  CHECK(h.tensors[0].begin == 8 + json.size());
  CHECK(h.tensors[0].end == 16 + json.size());
  CHECK(h.tensors[1].elem_size == 8);
  CHECK(h.tensors[2].shape == std::vector<int64_t>{0, 4});
  CHECK(h.metadata.at("format") == "bipo-tokenizer");
  CHECK(h.metadata.at("n") == "3");
}

TEST_CASE("safetensors header: malformed files give a bipo::Error naming the file",
          "[safetensors]") {
  CHECK_THROWS_WITH(parse({1, 2, 3}), Contains("'x.safetensors'") && Contains("shorter than 8"));
  auto b = image("{}");
  b[0] = 200;
  CHECK_THROWS_WITH(parse(b), Contains("header length 200 exceeds the file size 10"));
  CHECK_THROWS_WITH(parse(image("[1]")), Contains("not a JSON object"));
  CHECK_THROWS_WITH(parse(image(R"({"a":{"dtype":"F32","shape":[3],"data_offsets":[0,8]}})", 8)),
                    Contains("tensor 'a': shape [3] F32 needs 12 bytes, offsets give 8"));
  CHECK_THROWS_WITH(parse(image(R"({"a":{"dtype":"Q8","shape":[1],"data_offsets":[0,1]}})", 1)),
                    Contains("unsupported safetensors dtype 'Q8'"));
  CHECK_THROWS_WITH(parse(image(R"({"a":{"dtype":"U8","shape":[2],"data_offsets":[0,2]},)"
                                R"("b":{"dtype":"U8","shape":[2],"data_offsets":[1,3]}})", 3)),
                    Contains("overlap"));
  CHECK_THROWS_WITH(parse(image(R"({"a":[1,2]})")),
                    Contains("tensor 'a': expected an object {dtype, shape, data_offsets}"));
}

// Found by fuzz_safetensors review: a non-object __metadata__ was iterated as an object and threw
// nlohmann's invalid_iterator, not bipo::Error.
TEST_CASE("safetensors header: __metadata__ must be an object", "[safetensors][fuzz]") {
  CHECK_THROWS_AS(parse(image(R"({"__metadata__":"format"})")), bipo::Error);
  CHECK_THROWS_WITH(parse(image(R"({"__metadata__":[1]})")),
                    Contains("'x.safetensors': safetensors __metadata__ is a JSON array, "
                             "expected an object"));
}

// The element count wrapped around 2^64, so that a 2^32 x 2^32 F32 tensor "needed" 0 bytes and
// passed the offsets check; torch::empty then failed with its own error.
TEST_CASE("safetensors header: a shape whose size overflows is refused", "[safetensors][fuzz]") {
  CHECK_THROWS_WITH(
      parse(image(R"({"a":{"dtype":"F32","shape":[4294967296,4294967296],"data_offsets":[0,0]}})")),
      Contains("tensor 'a': shape [4294967296, 4294967296] F32 is too large (its byte count "
               "overflows)"));
  CHECK_THROWS_WITH(parse(image(R"({"a":{"dtype":"F32","shape":[-1],"data_offsets":[0,0]}})")),
                    Contains("negative dimension"));
  // A zero dimension makes any other size legal.
  CHECK(parse(image(R"({"a":{"dtype":"F32","shape":[4294967296,0],"data_offsets":[0,0]}})"))
            .tensors.size() == 1);
}

// Found by fuzz_safetensors: a dimension or offset written as a float (2.3e33) went through
// nlohmann's get<std::vector<int64_t>>(), whose cast is undefined for it, and a negative offset
// wrapped to 2^64 - 1.
TEST_CASE("safetensors header: shapes and offsets must be integers in range", "[safetensors][fuzz]") {
  CHECK_THROWS_WITH(parse(image(R"({"a":{"dtype":"F16","shape":[2.3e33],"data_offsets":[0,0]}})")),
                    "'x.safetensors': tensor 'a': shape must be a list of integers in range, got [2.3e+33]");
  CHECK_THROWS_WITH(parse(image(R"({"a":{"dtype":"F16","shape":[2.0],"data_offsets":[0,4]}})", 4)),
                    Contains("shape must be a list of integers in range, got [2.0]"));
  CHECK_THROWS_WITH(parse(image(R"({"a":{"dtype":"F16","shape":[2],"data_offsets":[-1,3]}})", 4)),
                    Contains("data_offsets must be a list of integers in range, got [-1,3]"));
  CHECK_THROWS_WITH(parse(image(R"({"a":{"dtype":"F16","shape":[18446744073709551615],"data_offsets":[0,4]}})", 4)),
                    Contains("shape must be a list of integers in range"));
  CHECK_THROWS_WITH(parse(image(R"({"a":{"dtype":"F16","shape":3,"data_offsets":[0,4]}})", 4)),
                    Contains("shape must be a list of integers, got 3"));
  CHECK(parse(image(R"({"a":{"dtype":"F16","shape":[2],"data_offsets":[0,4]}})", 4)).tensors.size() == 1);
}

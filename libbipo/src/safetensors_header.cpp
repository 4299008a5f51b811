#include "bipo/safetensors_header.h"

#include <fmt/format.h>

#include <algorithm>
#include <cstring>
#include <limits>
#include <nlohmann/json.hpp>

#include "bipo/error.h"

namespace bipo {
namespace {

struct DTypeSize {
  const char* name;
  int size;
};
constexpr DTypeSize kDTypes[] = {{"F32", 4}, {"F64", 8}, {"F16", 2}, {"BF16", 2}, {"I64", 8},
                                 {"I32", 4}, {"I16", 2}, {"I8", 1},  {"U8", 1},   {"BOOL", 1}};

std::string shape_str(const std::vector<int64_t>& s) {
  return fmt::format("[{}]", fmt::join(s, ", "));
}

// A JSON array of integers within T's range. nlohmann's get<std::vector<int64_t>>() casts a
// float such as 2.3e33 with undefined behaviour and wraps -1 to 2^64 - 1 for unsigned (found by
// fuzz_safetensors).
template <typename T>
std::vector<T> int_list(const nlohmann::json& v, const char* field) {
  if (!v.is_array()) throw Error(fmt::format("{} must be a list of integers, got {}", field, v.dump()));
  std::vector<T> out;
  for (const auto& x : v) {
    bool ok = false;
    if (x.is_number_unsigned()) {
      ok = x.get<uint64_t>() <= static_cast<uint64_t>(std::numeric_limits<T>::max());
    } else if (x.is_number_integer()) {
      const int64_t i = x.get<int64_t>();
      ok = std::numeric_limits<T>::is_signed ? true : i >= 0;
    }
    if (!ok) throw Error(fmt::format("{} must be a list of integers in range, got {}", field, v.dump()));
    out.push_back(x.is_number_unsigned() ? static_cast<T>(x.get<uint64_t>()) : static_cast<T>(x.get<int64_t>()));
  }
  return out;
}

}  // namespace

int safetensors_dtype_size(const std::string& dtype) {
  for (const auto& d : kDTypes)
    if (dtype == d.name) return d.size;
  return 0;
}

SafetensorsHeader parse_safetensors_header(const uint8_t* data, size_t size,
                                           const std::string& what) {
  if (size < 8) throw Error(what + ": not a safetensors file (shorter than 8 bytes)");
  uint64_t n = 0;
  for (int i = 0; i < 8; ++i) n |= static_cast<uint64_t>(data[i]) << (8 * i);
  if (n > size - 8)
    throw Error(fmt::format("{}: safetensors header length {} exceeds the file size {}", what, n,
                            size));
  nlohmann::json header;
  try {
    header = nlohmann::json::parse(data + 8, data + 8 + n);
  } catch (const std::exception& e) {
    throw Error(fmt::format("{}: bad safetensors header JSON: {}", what, e.what()));
  }
  if (!header.is_object()) throw Error(what + ": safetensors header is not a JSON object");
  const uint64_t data_start = 8 + n;
  const uint64_t data_size = size - data_start;
  SafetensorsHeader out;
  std::vector<std::pair<uint64_t, uint64_t>> ranges;
  for (auto it = header.begin(); it != header.end(); ++it) {
    const auto& v = it.value();
    if (it.key() == "__metadata__") {
      if (!v.is_object())
        throw Error(fmt::format("{}: safetensors __metadata__ is a JSON {}, expected an object",
                                what, v.type_name()));
      for (auto m = v.begin(); m != v.end(); ++m)
        out.metadata[m.key()] = m.value().is_string() ? m.value().get<std::string>() : m.value().dump();
      continue;
    }
    try {
      if (!v.is_object())
        throw Error(fmt::format("expected an object {{dtype, shape, data_offsets}}, got a JSON {}",
                                v.type_name()));
      SafetensorsTensorInfo t;
      t.name = it.key();
      t.dtype = v.at("dtype").get<std::string>();
      t.elem_size = safetensors_dtype_size(t.dtype);
      if (!t.elem_size) throw Error(fmt::format("unsupported safetensors dtype '{}'", t.dtype));
      t.shape = int_list<int64_t>(v.at("shape"), "shape");
      const auto offs = int_list<uint64_t>(v.at("data_offsets"), "data_offsets");
      if (offs.size() != 2 || offs[0] > offs[1] || offs[1] > data_size)
        throw Error(fmt::format("data_offsets out of range (data section has {} bytes)", data_size));
      // The byte count, with a check that it does not wrap around (a zero dimension first:
      // it makes any other size legal).
      uint64_t nbytes = static_cast<uint64_t>(t.elem_size);
      for (const int64_t d : t.shape) {
        if (d < 0) throw Error(fmt::format("negative dimension in shape {}", shape_str(t.shape)));
        if (d == 0) nbytes = 0;
      }
      for (const int64_t d : t.shape)
        if (__builtin_mul_overflow(nbytes, static_cast<uint64_t>(d), &nbytes))
          throw Error(fmt::format("shape {} {} is too large (its byte count overflows)",
                                  shape_str(t.shape), t.dtype));
      if (nbytes != offs[1] - offs[0])
        throw Error(fmt::format("shape {} {} needs {} bytes, offsets give {}", shape_str(t.shape),
                                t.dtype, nbytes, offs[1] - offs[0]));
      t.begin = data_start + offs[0];
      t.end = data_start + offs[1];
      ranges.emplace_back(offs[0], offs[1]);
      out.tensors.push_back(std::move(t));
    } catch (const Error& e) {
      throw Error(fmt::format("{}: tensor '{}': {}", what, it.key(), e.what()));
    } catch (const std::exception& e) {
      throw Error(fmt::format("{}: tensor '{}': bad header entry: {}", what, it.key(), e.what()));
    }
  }
  std::sort(ranges.begin(), ranges.end());
  for (size_t i = 1; i < ranges.size(); ++i)
    if (ranges[i].first < ranges[i - 1].second)
      throw Error(what + ": safetensors tensors overlap");
  return out;
}

}  // namespace bipo

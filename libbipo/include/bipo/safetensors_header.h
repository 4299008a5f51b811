// The header of a safetensors file, parsed without LibTorch (read_safetensors in
// bipo/state_dict.h builds tensors from it; the fuzz targets use it alone).
//
// Layout: u64 little-endian header length N, N bytes of JSON {"name": {"dtype": "F32",
// "shape": [..], "data_offsets": [begin, end]}, ..., "__metadata__": {"k": "v"}}, then the data
// section that the offsets index.
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace bipo {

struct SafetensorsTensorInfo {
  std::string name;
  std::string dtype;           // "F32", "F64", "F16", "BF16", "I64", "I32", "I16", "I8", "U8", "BOOL"
  int elem_size = 0;           // bytes per element of dtype
  std::vector<int64_t> shape;  // each >= 0; the product times elem_size fits in the data section
  uint64_t begin = 0, end = 0;  // byte range in the file (absolute, data_offsets + 8 + N)
};

struct SafetensorsHeader {
  std::vector<SafetensorsTensorInfo> tensors;   // in key order
  std::map<std::string, std::string> metadata;  // __metadata__ (non-string values as JSON text)
};

// Bytes per element of a safetensors dtype name, or 0 when it is not one we read.
int safetensors_dtype_size(const std::string& dtype);

// Parses and checks the header of the file image data[0, size). `what` names the file in errors
// ("'x.safetensors'"). Throws bipo::Error on a short file, a header length past the end, bad JSON,
// a non-object header or __metadata__, an unknown dtype, a negative or overflowing shape, offsets
// out of range or not matching the shape, and overlapping tensors.
SafetensorsHeader parse_safetensors_header(const uint8_t* data, size_t size,
                                           const std::string& what);

}  // namespace bipo

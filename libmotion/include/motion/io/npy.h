// NumPy .npy reading and writing (format versions 1.0, 2.0 and 3.0).
//
// Supported: little-endian (or byte-order-free) bool, int8..int64, uint8..uint64, float16
// (read only), float32 and float64, C order. Fortran order, big-endian data, object arrays and
// malformed headers are rejected with a motion::Error that names the file and the bad value.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "motion/core/array.h"  // DType, NpyArray, make_npy

namespace motion {

// Parses a whole .npy image. `what` names the source in error messages.
NpyArray parse_npy(const uint8_t* data, size_t size, const std::string& what);
// Reads a .npy file. Throws motion::Error("'<path>': ...") on any problem.
NpyArray read_npy(const std::string& path);
// Reads a .npy file and converts it to float32 / float64 / int64.
FloatArray read_npy_f32(const std::string& path);
DoubleArray read_npy_f64(const std::string& path);
IntArray read_npy_i64(const std::string& path);

// Serializes to a version 1.0 image (2.0 when the header does not fit in 65535 bytes).
std::vector<uint8_t> encode_npy(const NpyArray& a);

// Writes atomically (temporary file + rename). "-" writes to stdout.
void write_npy(const std::string& path, const NpyArray& a);
template <typename T>
void write_npy(const std::string& path, const Array<T>& a) {
  write_npy(path, make_npy(a));
}

}  // namespace motion

#include "motion/io/npy.h"

#include <fmt/format.h>

#include <cmath>
#include <cstring>
#include <limits>

#include "motion/core/error.h"
#include "motion/io/file.h"

namespace motion {
namespace {



// A tiny parser for the Python dict literal of the .npy header.
class HeaderParser {
 public:
  HeaderParser(std::string s, const std::string& what) : s_(std::move(s)), what_(what) {}

  void parse(std::string& descr, bool& fortran, Shape& shape) {
    bool have_descr = false, have_order = false, have_shape = false;
    skip_ws();
    expect('{');
    while (true) {
      skip_ws();
      if (peek() == '}') { ++i_; break; }
      const std::string key = parse_string();
      skip_ws();
      expect(':');
      skip_ws();
      if (key == "descr") {
        if (peek() != '\'' && peek() != '"') fail("'descr' is not a string (structured dtypes are not supported)");
        descr = parse_string();
        have_descr = true;
      } else if (key == "fortran_order") {
        fortran = parse_bool();
        have_order = true;
      } else if (key == "shape") {
        shape = parse_tuple();
        have_shape = true;
      } else {
        fail(fmt::format("unexpected header key '{}'", key));
      }
      skip_ws();
      if (peek() == ',') { ++i_; continue; }
      skip_ws();
      if (peek() == '}') { ++i_; break; }
      fail("expected ',' or '}' in header");
    }
    if (!have_descr || !have_order || !have_shape)
      fail("header lacks one of 'descr', 'fortran_order', 'shape'");
  }

 private:
  char peek() const { return i_ < s_.size() ? s_[i_] : '\0'; }
  void skip_ws() { while (i_ < s_.size() && std::isspace(static_cast<unsigned char>(s_[i_]))) ++i_; }
  [[noreturn]] void fail(const std::string& msg) const {
    throw Error(fmt::format("{}: bad .npy header: {} (header: {})", what_, msg, s_.substr(0, 200)));
  }
  void expect(char c) {
    if (peek() != c) fail(fmt::format("expected '{}' at offset {}", c, i_));
    ++i_;
  }
  std::string parse_string() {
    const char q = peek();
    if (q != '\'' && q != '"') fail("expected a quoted string");
    ++i_;
    const size_t start = i_;
    while (i_ < s_.size() && s_[i_] != q) ++i_;
    if (i_ >= s_.size()) fail("unterminated string");
    return s_.substr(start, i_++ - start);
  }
  bool parse_bool() {
    if (s_.compare(i_, 4, "True") == 0) { i_ += 4; return true; }
    if (s_.compare(i_, 5, "False") == 0) { i_ += 5; return false; }
    fail("'fortran_order' is not True or False");
  }
  Shape parse_tuple() {
    Shape shape;
    expect('(');
    while (true) {
      skip_ws();
      if (peek() == ')') { ++i_; break; }
      if (!std::isdigit(static_cast<unsigned char>(peek()))) fail("shape entries must be non-negative integers");
      int64_t v = 0;
      while (std::isdigit(static_cast<unsigned char>(peek()))) {
        if (v > (std::numeric_limits<int64_t>::max() - 9) / 10) fail("shape entry overflows");
        v = v * 10 + (s_[i_++] - '0');
      }
      if (peek() == 'L') ++i_;  // Python 2 long suffix
      shape.push_back(v);
      skip_ws();
      if (peek() == ',') { ++i_; continue; }
      skip_ws();
      if (peek() == ')') { ++i_; break; }
      fail("expected ',' or ')' in shape");
    }
    if (shape.size() > 32) fail("more than 32 dimensions");
    return shape;
  }

  std::string s_;
  const std::string& what_;
  size_t i_ = 0;
};

DType parse_descr(const std::string& descr, const std::string& what) {
  if (descr.size() < 2) throw Error(fmt::format("{}: unsupported dtype '{}'", what, descr));
  const char order = descr[0];
  const char kind = descr[1];
  const std::string size_str = descr.substr(2);
  int size = 0;
  for (char c : size_str) {
    if (!std::isdigit(static_cast<unsigned char>(c)))
      throw Error(fmt::format("{}: unsupported dtype '{}'", what, descr));
    size = size * 10 + (c - '0');
    if (size > 64) break;
  }
  if (order == '>' && size > 1)
    throw Error(fmt::format("{}: big-endian data ('{}') is not supported; save it little-endian "
                            "(arr.astype(arr.dtype.newbyteorder('<')))", what, descr));
  if (order != '<' && order != '|' && order != '=' && order != '>')
    throw Error(fmt::format("{}: unsupported byte order in dtype '{}'", what, descr));
  DType t;
  if (dtype_from_numpy(kind, size, t)) return t;
  throw Error(fmt::format("{}: unsupported dtype '{}' (expected bool, int, uint or float)", what, descr));
}


}  // namespace


NpyArray parse_npy(const uint8_t* data, size_t size, const std::string& what) {
  static const uint8_t kMagic[6] = {0x93, 'N', 'U', 'M', 'P', 'Y'};
  if (size < 10 || std::memcmp(data, kMagic, 6) != 0)
    throw Error(fmt::format("{}: not a .npy file (missing \\x93NUMPY magic)", what));
  const int major = data[6], minor = data[7];
  size_t header_len, offset;
  if (major == 1) {
    header_len = data[8] | (static_cast<size_t>(data[9]) << 8);
    offset = 10;
  } else if (major == 2 || major == 3) {
    if (size < 12) throw Error(fmt::format("{}: truncated .npy header", what));
    header_len = data[8] | (static_cast<size_t>(data[9]) << 8) | (static_cast<size_t>(data[10]) << 16) |
                 (static_cast<size_t>(data[11]) << 24);
    offset = 12;
  } else {
    throw Error(fmt::format("{}: unsupported .npy format version {}.{} (expected 1.0, 2.0 or 3.0)", what,
                            major, minor));
  }
  if (header_len > size - offset)
    throw Error(fmt::format("{}: truncated .npy header: needs {} bytes, file has {}", what,
                            header_len, size - offset));
  std::string header(reinterpret_cast<const char*>(data + offset), header_len);
  NpyArray a;
  std::string descr;
  bool fortran = false;
  HeaderParser(header, what).parse(descr, fortran, a.shape);
  a.dtype = parse_descr(descr, what);
  if (fortran) {
    int n_big = 0;
    for (auto d : a.shape) n_big += d > 1;
    if (n_big > 1)
      throw Error(fmt::format("{}: Fortran-order arrays are not supported; save with "
                              "np.ascontiguousarray(arr)", what));
  }
  const size_t data_off = offset + header_len;
  // Overflow-safe element count.
  uint64_t n = 1;
  for (auto d : a.shape) {
    if (d != 0 && n > std::numeric_limits<uint64_t>::max() / 16 / static_cast<uint64_t>(d))
      throw Error(fmt::format("{}: shape {} is too large", what, shape_str(a.shape)));
    n *= static_cast<uint64_t>(d);
  }
  const uint64_t nbytes = n * dtype_size(a.dtype);
  const uint64_t have = size - data_off;
  if (have < nbytes)
    throw Error(fmt::format("{}: truncated data: shape {} {} needs {} bytes, file has {}", what,
                            shape_str(a.shape), dtype_name(a.dtype), nbytes, have));
  if (have > nbytes)
    throw Error(fmt::format("{}: {} trailing bytes after the data of shape {} {}", what, have - nbytes,
                            shape_str(a.shape), dtype_name(a.dtype)));
  a.bytes.assign(data + data_off, data + data_off + nbytes);
  return a;
}

NpyArray read_npy(const std::string& path) {
  const auto bytes = read_file(path);
  return parse_npy(bytes.data(), bytes.size(), fmt::format("'{}'", path));
}

FloatArray read_npy_f32(const std::string& path) { return read_npy(path).to<float>(); }
DoubleArray read_npy_f64(const std::string& path) { return read_npy(path).to<double>(); }
IntArray read_npy_i64(const std::string& path) { return read_npy(path).to<int64_t>(); }

std::vector<uint8_t> encode_npy(const NpyArray& a) {
  if (static_cast<uint64_t>(a.numel()) * dtype_size(a.dtype) != a.bytes.size())
    throw Error(fmt::format("encode_npy: shape {} {} needs {} bytes, have {}", shape_str(a.shape),
                            dtype_name(a.dtype), a.numel() * static_cast<int64_t>(dtype_size(a.dtype)),
                            a.bytes.size()));
  std::string shape = "(";
  for (size_t i = 0; i < a.shape.size(); ++i) shape += fmt::format("{}, ", a.shape[i]);
  if (a.shape.size() > 1) shape.resize(shape.size() - 2);
  else if (a.shape.size() == 1) shape.pop_back();
  shape += ")";
  std::string header = fmt::format("{{'descr': '{}', 'fortran_order': False, 'shape': {}, }}",
                                   dtype_descr(a.dtype), shape);
  int major = 1;
  size_t prefix = 10;
  if (header.size() + 1 + prefix > 65535) { major = 2; prefix = 12; }
  const size_t total = ((prefix + header.size() + 1 + 63) / 64) * 64;
  header.append(total - prefix - header.size() - 1, ' ');
  header.push_back('\n');
  std::vector<uint8_t> out = {0x93, 'N', 'U', 'M', 'P', 'Y', static_cast<uint8_t>(major), 0};
  const size_t hl = header.size();
  out.push_back(static_cast<uint8_t>(hl & 0xff));
  out.push_back(static_cast<uint8_t>((hl >> 8) & 0xff));
  if (major == 2) {
    out.push_back(static_cast<uint8_t>((hl >> 16) & 0xff));
    out.push_back(static_cast<uint8_t>((hl >> 24) & 0xff));
  }
  out.insert(out.end(), header.begin(), header.end());
  out.insert(out.end(), a.bytes.begin(), a.bytes.end());
  return out;
}


void write_npy(const std::string& path, const NpyArray& a) {
  const auto bytes = encode_npy(a);
  write_file_atomic(path, bytes.data(), bytes.size());
}

}  // namespace motion

#include "motion/io/npy.h"

#include <fmt/format.h>

#include <cmath>
#include <cstring>
#include <limits>

#include "motion/core/error.h"
#include "motion/io/file.h"

namespace motion {
namespace {

struct DTypeInfo {
  DType type;
  char kind;  // numpy kind: b, i, u, f
  int size;
  const char* name;
};

constexpr DTypeInfo kDTypes[] = {
    {DType::kBool, 'b', 1, "bool"},     {DType::kI8, 'i', 1, "int8"},
    {DType::kU8, 'u', 1, "uint8"},      {DType::kI16, 'i', 2, "int16"},
    {DType::kU16, 'u', 2, "uint16"},    {DType::kI32, 'i', 4, "int32"},
    {DType::kU32, 'u', 4, "uint32"},    {DType::kI64, 'i', 8, "int64"},
    {DType::kU64, 'u', 8, "uint64"},    {DType::kF16, 'f', 2, "float16"},
    {DType::kF32, 'f', 4, "float32"},   {DType::kF64, 'f', 8, "float64"},
};

const DTypeInfo& info(DType t) { return kDTypes[static_cast<int>(t)]; }

float half_to_float(uint16_t h) {
  const uint32_t sign = (h >> 15) & 1, exp = (h >> 10) & 0x1f, mant = h & 0x3ff;
  float v;
  if (exp == 0) v = std::ldexp(static_cast<float>(mant), -24);
  else if (exp == 31) v = mant ? std::numeric_limits<float>::quiet_NaN() : std::numeric_limits<float>::infinity();
  else v = std::ldexp(static_cast<float>(mant | 0x400), static_cast<int>(exp) - 25);
  return sign ? -v : v;
}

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
  for (const auto& d : kDTypes)
    if (d.kind == kind && d.size == size) return d.type;
  throw Error(fmt::format("{}: unsupported dtype '{}' (expected bool, int, uint or float)", what, descr));
}

template <typename Src, typename T>
void convert(const uint8_t* src, T* dst, int64_t n) {
  for (int64_t i = 0; i < n; ++i) {
    Src v;
    std::memcpy(&v, src + i * sizeof(Src), sizeof(Src));
    dst[i] = static_cast<T>(v);
  }
}

}  // namespace

size_t dtype_size(DType t) { return static_cast<size_t>(info(t).size); }
const char* dtype_name(DType t) { return info(t).name; }
std::string dtype_descr(DType t) {
  const auto& d = info(t);
  return fmt::format("{}{}{}", d.size == 1 ? '|' : '<', d.kind, d.size);
}

template <> DType dtype_of<bool>() { return DType::kBool; }
template <> DType dtype_of<int8_t>() { return DType::kI8; }
template <> DType dtype_of<uint8_t>() { return DType::kU8; }
template <> DType dtype_of<int16_t>() { return DType::kI16; }
template <> DType dtype_of<uint16_t>() { return DType::kU16; }
template <> DType dtype_of<int32_t>() { return DType::kI32; }
template <> DType dtype_of<uint32_t>() { return DType::kU32; }
template <> DType dtype_of<int64_t>() { return DType::kI64; }
template <> DType dtype_of<uint64_t>() { return DType::kU64; }
template <> DType dtype_of<float>() { return DType::kF32; }
template <> DType dtype_of<double>() { return DType::kF64; }

template <typename T>
Array<T> NpyArray::to() const {
  Array<T> out(shape);
  const int64_t n = numel();
  const uint8_t* p = bytes.data();
  switch (dtype) {
    case DType::kBool: convert<uint8_t>(p, out.ptr(), n); break;
    case DType::kI8: convert<int8_t>(p, out.ptr(), n); break;
    case DType::kU8: convert<uint8_t>(p, out.ptr(), n); break;
    case DType::kI16: convert<int16_t>(p, out.ptr(), n); break;
    case DType::kU16: convert<uint16_t>(p, out.ptr(), n); break;
    case DType::kI32: convert<int32_t>(p, out.ptr(), n); break;
    case DType::kU32: convert<uint32_t>(p, out.ptr(), n); break;
    case DType::kI64: convert<int64_t>(p, out.ptr(), n); break;
    case DType::kU64: convert<uint64_t>(p, out.ptr(), n); break;
    case DType::kF16:
      for (int64_t i = 0; i < n; ++i) {
        uint16_t h;
        std::memcpy(&h, p + 2 * i, 2);
        out.data[static_cast<size_t>(i)] = static_cast<T>(half_to_float(h));
      }
      break;
    case DType::kF32: convert<float>(p, out.ptr(), n); break;
    case DType::kF64: convert<double>(p, out.ptr(), n); break;
  }
  return out;
}

template Array<float> NpyArray::to<float>() const;
template Array<double> NpyArray::to<double>() const;
template Array<int64_t> NpyArray::to<int64_t>() const;
template Array<int32_t> NpyArray::to<int32_t>() const;
template Array<uint8_t> NpyArray::to<uint8_t>() const;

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

template <typename T>
NpyArray make_npy(const Array<T>& a) {
  if (a.numel() != shape_numel(a.shape))
    throw Error(fmt::format("make_npy: shape {} needs {} values, array has {}", shape_str(a.shape),
                            shape_numel(a.shape), a.numel()));
  NpyArray n;
  n.dtype = dtype_of<T>();
  n.shape = a.shape;
  n.bytes.resize(a.data.size() * sizeof(T));
  if (!a.data.empty()) std::memcpy(n.bytes.data(), a.data.data(), n.bytes.size());
  return n;
}

template NpyArray make_npy(const Array<float>&);
template NpyArray make_npy(const Array<double>&);
template NpyArray make_npy(const Array<int64_t>&);
template NpyArray make_npy(const Array<int32_t>&);
template NpyArray make_npy(const Array<uint8_t>&);

void write_npy(const std::string& path, const NpyArray& a) {
  const auto bytes = encode_npy(a);
  write_file_atomic(path, bytes.data(), bytes.size());
}

}  // namespace motion

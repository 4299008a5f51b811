#include "motion/data/h5pack.h"

#include <fmt/format.h>
#include <hdf5.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <filesystem>
#include <set>
#include <type_traits>

#include "motion/core/error.h"
#include "motion/io/npy.h"

namespace motion {
namespace {

constexpr const char* kPackMagic = "bipo-motion dataset pack";

// Owns an HDF5 id and closes it with the matching H5?close.
class Handle {
 public:
  Handle(hid_t id, herr_t (*close)(hid_t)) : id_(id), close_(close) {}
  ~Handle() {
    if (id_ >= 0) close_(id_);
  }
  Handle(Handle&& o) noexcept : id_(o.id_), close_(o.close_) { o.id_ = -1; }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  operator hid_t() const { return id_; }
  bool ok() const { return id_ >= 0; }

 private:
  hid_t id_;
  herr_t (*close_)(hid_t);
};

// Silences HDF5's own error stack printing while a pack function runs.
class QuietHdf5 {
 public:
  QuietHdf5() {
    H5Eget_auto2(H5E_DEFAULT, &func_, &data_);
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  }
  ~QuietHdf5() { H5Eset_auto2(H5E_DEFAULT, func_, data_); }

 private:
  H5E_auto2_t func_ = nullptr;
  void* data_ = nullptr;
};

struct Ctx {
  std::string path;
  uint64_t file_size = 0;  // bytes of the file itself: no dataset can store more
  void check(herr_t r, const std::string& what) const {
    if (r < 0) throw Error(fmt::format("'{}': HDF5: {} failed", path, what));
  }
  hid_t check_id(hid_t id, const std::string& what) const {
    if (id < 0) throw Error(fmt::format("'{}': HDF5: {} failed", path, what));
    return id;
  }
};

// Version 1 stored strings as HDF5 variable-length strings. Reading those goes through libhdf5's
// global heap, where libhdf5 1.10 crashes, hangs or allocates gigabytes on corrupt files
// (fuzz/README.md), so version 2 stores none: a list of strings is one uint8 dataset of the
// strings, each followed by a NUL byte, and a string attribute is a fixed-length string.
Handle vlen_string_type() {
  Handle t(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_size(t, H5T_VARIABLE);
  H5Tset_cset(t, H5T_CSET_UTF8);
  return t;
}

Handle fixed_string_type(size_t size) {
  Handle t(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_size(t, std::max<size_t>(size, 1));
  H5Tset_strpad(t, H5T_STR_NULLPAD);
  H5Tset_cset(t, H5T_CSET_UTF8);
  return t;
}

void write_array(const Ctx& c, hid_t file, const char* name, hid_t type, const std::vector<hsize_t>& dims,
                 const void* data) {
  Handle space(c.check_id(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr),
                          fmt::format("creating the dataspace of /{}", name)),
               H5Sclose);
  Handle ds(c.check_id(H5Dcreate2(file, name, type, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
                       fmt::format("creating /{}", name)),
            H5Dclose);
  const bool empty = std::any_of(dims.begin(), dims.end(), [](hsize_t d) { return d == 0; });
  if (!empty) c.check(H5Dwrite(ds, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data), fmt::format("writing /{}", name));
}

void write_strings(const Ctx& c, hid_t file, const char* name, const std::vector<std::string>& s) {
  std::vector<uint8_t> bytes;
  for (const auto& x : s) {
    if (x.find('\0') != std::string::npos)
      throw Error(fmt::format("'{}': /{}: the string '{}' holds a NUL byte, which a pack cannot store",
                              c.path, name, x.substr(0, x.find('\0'))));
    bytes.insert(bytes.end(), x.begin(), x.end());
    bytes.push_back(0);
  }
  write_array(c, file, name, H5T_NATIVE_UINT8, {bytes.size()}, bytes.data());
}

void write_attr(const Ctx& c, hid_t obj, const char* name, hid_t type, const void* value) {
  Handle space(H5Screate(H5S_SCALAR), H5Sclose);
  Handle a(c.check_id(H5Acreate2(obj, name, type, space, H5P_DEFAULT, H5P_DEFAULT),
                      fmt::format("creating attribute {}", name)),
           H5Aclose);
  c.check(H5Awrite(a, type, value), fmt::format("writing attribute {}", name));
}

void write_attr_string(const Ctx& c, hid_t obj, const char* name, const std::string& v) {
  Handle t = fixed_string_type(v.size());
  std::string padded = v;
  padded.resize(std::max<size_t>(v.size(), 1), '\0');
  write_attr(c, obj, name, t, padded.data());
}

// ---- reading ----

Handle open_dataset(const Ctx& c, hid_t file, const char* name) {
  if (H5Lexists(file, name, H5P_DEFAULT) <= 0)
    throw Error(fmt::format("'{}': not a dataset pack: /{} is missing", c.path, name));
  return Handle(c.check_id(H5Dopen2(file, name, H5P_DEFAULT), fmt::format("opening /{}", name)), H5Dclose);
}

std::vector<hsize_t> dims_of(const Ctx& c, hid_t ds, const char* name) {
  Handle space(c.check_id(H5Dget_space(ds), fmt::format("reading the shape of /{}", name)), H5Sclose);
  const int n = H5Sget_simple_extent_ndims(space);
  if (n < 0) throw Error(fmt::format("'{}': HDF5: reading the shape of /{} failed", c.path, name));
  std::vector<hsize_t> d(n);
  H5Sget_simple_extent_dims(space, d.data(), nullptr);
  return d;
}

// A corrupt dataspace can claim any shape, and a corrupt layout message any storage size:
// before allocating for `n` elements of `elem_size` bytes, check that the dataset's storage holds
// that much data and that the file is large enough to hold the storage (found by fuzz_h5pack:
// a layout claiming 44 TB made the reader allocate them). Only the layouts that write_pack makes
// are read (contiguous, or compact for small data), so that no compression can multiply a small
// file into a large allocation.
void check_storage(const Ctx& c, hid_t ds, const char* name, uint64_t n, size_t elem_size,
                   const std::vector<hsize_t>& dims) {
  const uint64_t stored = H5Dget_storage_size(ds);
  Handle dcpl(c.check_id(H5Dget_create_plist(ds), fmt::format("reading the layout of /{}", name)),
              H5Pclose);
  const H5D_layout_t layout = H5Pget_layout(dcpl);
  if (layout != H5D_CONTIGUOUS && layout != H5D_COMPACT)
    throw Error(fmt::format("'{}': /{} is stored {}; a dataset pack stores its data contiguously", c.path, name,
                            layout == H5D_CHUNKED ? "in chunks" : "virtually"));
  const bool overflow = n > UINT64_MAX / elem_size;
  if (overflow || n * elem_size > stored)
    throw Error(fmt::format("'{}': /{} of shape [{}] needs {} bytes, the file stores {} for it",
                            c.path, name, fmt::join(dims, ", "),
                            overflow ? std::string("more than 2^64") : std::to_string(n * elem_size),
                            stored));
  if (stored > c.file_size)
    throw Error(fmt::format("'{}': /{} claims {} bytes of storage in a file of {} bytes", c.path, name, stored,
                            c.file_size));
}

const char* class_name(H5T_class_t k) {
  switch (k) {
    case H5T_INTEGER: return "integer";
    case H5T_FLOAT: return "float";
    case H5T_STRING: return "string";
    case H5T_COMPOUND: return "compound";
    case H5T_ARRAY: return "array";
    case H5T_VLEN: return "variable-length";
    case H5T_ENUM: return "enum";
    case H5T_REFERENCE: return "reference";
    case H5T_OPAQUE: return "opaque";
    case H5T_BITFIELD: return "bitfield";
    case H5T_TIME: return "time";
    default: return "unknown";
  }
}

// Refuses a dataset whose element type is not of class `want` before anything reads it, so that
// no data goes through libhdf5's type conversions between unrelated classes.
void expect_class(const Ctx& c, hid_t ds, const char* name, H5T_class_t want) {
  Handle t(c.check_id(H5Dget_type(ds), fmt::format("reading the type of /{}", name)), H5Tclose);
  const H5T_class_t got = H5Tget_class(t);
  if (got != want)
    throw Error(fmt::format("'{}': /{} holds {} data, expected {}", c.path, name, class_name(got),
                            class_name(want)));
}

template <typename T>
std::vector<T> read_numeric(const Ctx& c, hid_t file, const char* name, hid_t mem_type, int ndim,
                            std::vector<hsize_t>* dims_out = nullptr) {
  Handle ds = open_dataset(c, file, name);
  expect_class(c, ds, name, std::is_floating_point_v<T> ? H5T_FLOAT : H5T_INTEGER);
  const auto dims = dims_of(c, ds, name);
  if (static_cast<int>(dims.size()) != ndim)
    throw Error(fmt::format("'{}': /{}: expected {} dimension(s), got {}", c.path, name, ndim, dims.size()));
  uint64_t n = 1;
  for (auto d : dims) n = __builtin_mul_overflow(n, d, &n) ? UINT64_MAX : n;
  check_storage(c, ds, name, n, sizeof(T), dims);
  std::vector<T> out(n);
  if (n) c.check(H5Dread(ds, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()), fmt::format("reading /{}", name));
  if (dims_out) *dims_out = dims;
  return out;
}

// Version 2: the strings, each followed by a NUL byte, in one uint8 dataset.
std::vector<std::string> read_strings(const Ctx& c, hid_t file, const char* name) {
  const auto bytes = read_numeric<uint8_t>(c, file, name, H5T_NATIVE_UINT8, 1);
  if (!bytes.empty() && bytes.back() != 0)
    throw Error(fmt::format("'{}': /{}: the string list does not end with a NUL byte ({} bytes)", c.path,
                            name, bytes.size()));
  std::vector<std::string> out;
  for (size_t b = 0; b < bytes.size();) {
    size_t e = b;
    while (bytes[e] != 0) ++e;
    out.emplace_back(reinterpret_cast<const char*>(bytes.data()) + b, e - b);
    b = e + 1;
  }
  return out;
}

// Version 1: variable-length strings (through libhdf5's global heap; see vlen_string_type).
std::vector<std::string> read_vlen_strings(const Ctx& c, hid_t file, const char* name) {
  Handle ds = open_dataset(c, file, name);
  {
    Handle ft(c.check_id(H5Dget_type(ds), fmt::format("reading the type of /{}", name)), H5Tclose);
    if (H5Tget_class(ft) != H5T_STRING || H5Tis_variable_str(ft) <= 0)
      throw Error(fmt::format("'{}': /{} holds {} data, expected variable-length strings (pack version 1)",
                              c.path, name, class_name(H5Tget_class(ft))));
  }
  const auto dims = dims_of(c, ds, name);
  if (dims.size() != 1) throw Error(fmt::format("'{}': /{}: expected a list of strings", c.path, name));
  check_storage(c, ds, name, dims[0], sizeof(char*), dims);  // the file holds 16-byte heap ids
  Handle t = vlen_string_type();
  std::vector<char*> p(dims[0], nullptr);
  std::vector<std::string> out;
  if (p.empty()) return out;
  c.check(H5Dread(ds, t, H5S_ALL, H5S_ALL, H5P_DEFAULT, p.data()), fmt::format("reading /{}", name));
  for (char* s : p) out.emplace_back(s ? s : "");
  Handle space(H5Dget_space(ds), H5Sclose);
  H5Dvlen_reclaim(t, space, H5P_DEFAULT, p.data());
  return out;
}

bool has_attr(hid_t obj, const char* name) { return H5Aexists(obj, name) > 0; }

// Opens attribute `name`, which must hold exactly one element.
Handle open_attr(const Ctx& c, hid_t obj, const char* name) {
  if (!has_attr(obj, name)) throw Error(fmt::format("'{}': not a dataset pack: no '{}' attribute", c.path, name));
  Handle a(c.check_id(H5Aopen(obj, name, H5P_DEFAULT), fmt::format("opening attribute {}", name)), H5Aclose);
  Handle space(c.check_id(H5Aget_space(a), fmt::format("reading the shape of attribute {}", name)), H5Sclose);
  const hssize_t n = H5Sget_simple_extent_npoints(space);
  if (n != 1)
    throw Error(fmt::format("'{}': attribute '{}' holds {} values, expected 1", c.path, name, n));
  return a;
}

bool attr_is_vlen_string(const Ctx& c, hid_t obj, const char* name) {
  Handle a = open_attr(c, obj, name);
  Handle ft(c.check_id(H5Aget_type(a), fmt::format("reading the type of attribute {}", name)), H5Tclose);
  return H5Tget_class(ft) == H5T_STRING && H5Tis_variable_str(ft) > 0;
}

// A fixed-length string attribute (version 2), or with `allow_vlen` a variable-length one.
std::string read_attr_string(const Ctx& c, hid_t obj, const char* name, bool allow_vlen) {
  Handle a = open_attr(c, obj, name);
  Handle ft(c.check_id(H5Aget_type(a), fmt::format("reading the type of attribute {}", name)), H5Tclose);
  if (H5Tget_class(ft) != H5T_STRING)
    throw Error(fmt::format("'{}': attribute '{}' is not a string", c.path, name));
  if (H5Tis_variable_str(ft) > 0) {
    if (!allow_vlen)
      throw Error(fmt::format("'{}': attribute '{}' is a variable-length string, which only pack version 1 "
                              "stores", c.path, name));
    Handle t = vlen_string_type();
    char* p = nullptr;
    c.check(H5Aread(a, t, &p), fmt::format("reading attribute {}", name));
    std::string s = p ? p : "";
    Handle space(H5Aget_space(a), H5Sclose);
    H5Dvlen_reclaim(t, space, H5P_DEFAULT, &p);
    return s;
  }
  const size_t size = H5Tget_size(ft);
  const hsize_t stored = H5Aget_storage_size(a);
  if (size == 0 || size > stored)
    throw Error(fmt::format("'{}': attribute '{}': a string of {} bytes, the file stores {} for it", c.path,
                            name, size, stored));
  Handle t = fixed_string_type(size);
  std::string s(size, '\0');
  c.check(H5Aread(a, t, s.data()), fmt::format("reading attribute {}", name));
  s.resize(std::strlen(s.c_str()));
  return s;
}

template <typename T>
T read_attr_num(const Ctx& c, hid_t obj, const char* name, hid_t mem_type) {
  Handle a = open_attr(c, obj, name);
  {
    Handle ft(c.check_id(H5Aget_type(a), fmt::format("reading the type of attribute {}", name)), H5Tclose);
    const H5T_class_t k = H5Tget_class(ft);
    if (k != H5T_INTEGER && k != H5T_FLOAT)
      throw Error(fmt::format("'{}': attribute '{}' holds {} data, expected a number", c.path, name,
                              class_name(k)));
  }
  T v{};
  c.check(H5Aread(a, mem_type, &v), fmt::format("reading attribute {}", name));
  return v;
}

std::set<std::string> read_id_set(const std::string& file) {
  std::set<std::string> s;
  std::ifstream in(file);
  for (std::string line; std::getline(in, line);) {
    while (!line.empty() && std::isspace(static_cast<unsigned char>(line.back()))) line.pop_back();
    if (!line.empty()) s.insert(line);
  }
  return s;
}

}  // namespace

FloatArray DatasetPack::clip(int64_t i) const {
  const int64_t d = feature_dim(), b = offsets.at(i), n = length(i);
  FloatArray out({n, d});
  std::copy_n(features.ptr() + b * d, n * d, out.ptr());
  return out;
}

std::vector<int64_t> DatasetPack::split_indices(const std::string& split) const {
  std::vector<int64_t> out;
  if (split != "train" && split != "val" && split != "test" && split != "train_val" && split != "all")
    throw Error(fmt::format("'{}': unknown split '{}' (expected train, val, test, train_val or all)",
                            source, split));
  for (int64_t i = 0; i < n_clips(); ++i) {
    const auto& s = splits[i];
    if (split == "all" || s == split || (split == "train_val" && (s == "train" || s == "val")))
      out.push_back(i);
  }
  return out;
}

void write_pack(const Dataset& ds, const std::string& path, const std::string& split) {
  const auto ids = ds.split_ids(split);
  if (ids.empty()) throw Error(fmt::format("'{}': split '{}' has no clips to pack", ds.root(), split));
  std::set<std::string> sets[3];
  const char* kNames[3] = {"train", "val", "test"};
  for (int k = 0; k < 3; ++k) sets[k] = read_id_set(fmt::format("{}/{}.txt", ds.root(), kNames[k]));

  std::vector<float> rows;
  std::vector<int64_t> offsets = {0}, lengths, cap_offsets = {0};
  std::vector<std::string> splits, caption_lines;
  int64_t dim = -1;
  for (const auto& id : ids) {
    const auto f = ds.features(id);  // [N, D]
    const std::string what = fmt::format("'{}/new_joint_vecs/{}.npy'", ds.root(), id);
    if (f.ndim() != 2 || f.dim(0) < 1 || (dim >= 0 && f.dim(1) != dim))
      throw Error(fmt::format("{}: expected features [N, {}], got {}", what,
                              dim >= 0 ? std::to_string(dim) : "D", shape_str(f.shape)));
    dim = f.dim(1);
    for (int64_t i = 0; i < f.numel(); ++i)
      if (!std::isfinite(f.data[i]))
        throw Error(fmt::format("{}: non-finite value {} at frame {}", what, f.data[i], i / dim));
    rows.insert(rows.end(), f.data.begin(), f.data.end());
    offsets.push_back(offsets.back() + f.dim(0));
    lengths.push_back(f.dim(0));
    std::string s;
    for (int k = 0; k < 3 && s.empty(); ++k)
      if (sets[k].count(id)) s = kNames[k];
    splits.push_back(s);
    for (const auto& c : ds.captions(id)) caption_lines.push_back(format_caption_line(c));
    cap_offsets.push_back(static_cast<int64_t>(caption_lines.size()));
  }

  QuietHdf5 quiet;
  const std::string tmp = fmt::format("{}.tmp.{}", path, static_cast<long>(getpid()));
  const Ctx c{path};
  try {
    Handle file(c.check_id(H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT),
                           "creating the file"),
                H5Fclose);
    write_attr_string(c, file, "magic", kPackMagic);
    const int version = kPackVersion, fdim = static_cast<int>(dim);
    const double fps = ds.fps();
    write_attr(c, file, "version", H5T_NATIVE_INT, &version);
    write_attr(c, file, "feature_dim", H5T_NATIVE_INT, &fdim);
    write_attr(c, file, "fps", H5T_NATIVE_DOUBLE, &fps);
    write_attr_string(c, file, "source", ds.root());
    const hsize_t n = ids.size();
    write_array(c, file, "features", H5T_NATIVE_FLOAT, {static_cast<hsize_t>(offsets.back()), static_cast<hsize_t>(dim)}, rows.data());
    write_array(c, file, "offsets", H5T_NATIVE_INT64, {n + 1}, offsets.data());
    write_array(c, file, "lengths", H5T_NATIVE_INT64, {n}, lengths.data());
    write_strings(c, file, "names", ids);
    write_strings(c, file, "split", splits);
    write_array(c, file, "caption_offsets", H5T_NATIVE_INT64, {n + 1}, cap_offsets.data());
    write_strings(c, file, "captions", caption_lines);
    if (ds.has_stats()) {
      const auto mean = read_npy_f32(ds.mean_path()), sd = read_npy_f32(ds.std_path());
      if (mean.shape != Shape{dim} || sd.shape != Shape{dim})
        throw Error(fmt::format("'{}': Mean.npy/Std.npy: expected shape ({},), got {} and {}", ds.root(), dim,
                                shape_str(mean.shape), shape_str(sd.shape)));
      write_array(c, file, "mean", H5T_NATIVE_FLOAT, {static_cast<hsize_t>(dim)}, mean.ptr());
      write_array(c, file, "std", H5T_NATIVE_FLOAT, {static_cast<hsize_t>(dim)}, sd.ptr());
    }
    c.check(H5Fflush(file, H5F_SCOPE_GLOBAL), "flushing");
  } catch (...) {
    std::remove(tmp.c_str());
    throw;
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw Error(fmt::format("'{}': cannot rename the temporary file", path));
  }
}

DatasetPack read_pack(const std::string& path) {
  QuietHdf5 quiet;
  Ctx c{path};
  {
    std::error_code ec;
    const auto size = std::filesystem::file_size(path, ec);
    c.file_size = ec ? 0 : static_cast<uint64_t>(size);
  }
  if (H5Fis_hdf5(path.c_str()) <= 0) {
    std::ifstream probe(path);
    if (!probe) throw Error(fmt::format("'{}': no such file", path));
    throw Error(fmt::format("'{}': not an HDF5 file", path));
  }
  Handle file(c.check_id(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), "opening the file"), H5Fclose);
  // Only a version 1 pack stores variable-length strings, and only then does the reader read one.
  const bool vlen_magic = attr_is_vlen_string(c, file, "magic");
  if (!vlen_magic && read_attr_string(c, file, "magic", false) != kPackMagic)
    throw Error(fmt::format("'{}': not a dataset pack (wrong magic attribute)", path));
  const int version = read_attr_num<int>(c, file, "version", H5T_NATIVE_INT);
  if (version < 1 || version > kPackVersion)
    throw Error(fmt::format("'{}': Unsupported dataset pack version {}.", path, version));
  const bool v1 = version == 1;
  if (vlen_magic != v1)
    throw Error(fmt::format("'{}': a version {} pack whose magic attribute is {} string", path, version,
                            vlen_magic ? "a variable-length" : "a fixed-length"));
  if (v1 && read_attr_string(c, file, "magic", true) != kPackMagic)
    throw Error(fmt::format("'{}': not a dataset pack (wrong magic attribute)", path));
  const auto strings = [&](const char* name) {
    return v1 ? read_vlen_strings(c, file, name) : read_strings(c, file, name);
  };
  DatasetPack p;
  p.source = read_attr_string(c, file, "source", v1);
  p.fps = read_attr_num<double>(c, file, "fps", H5T_NATIVE_DOUBLE);
  std::vector<hsize_t> fdims;
  p.features.data = read_numeric<float>(c, file, "features", H5T_NATIVE_FLOAT, 2, &fdims);
  p.features.shape = {static_cast<int64_t>(fdims[0]), static_cast<int64_t>(fdims[1])};
  p.offsets = read_numeric<int64_t>(c, file, "offsets", H5T_NATIVE_INT64, 1);
  p.names = strings("names");
  p.splits = strings("split");
  const auto cap_off = read_numeric<int64_t>(c, file, "caption_offsets", H5T_NATIVE_INT64, 1);
  const auto caps = strings("captions");
  const size_t n = p.names.size();
  // Validate the index structure so that clip(i) can never read out of bounds.
  if (p.offsets.size() != n + 1 || p.splits.size() != n || cap_off.size() != n + 1)
    throw Error(fmt::format("'{}': inconsistent pack: {} names, {} offsets, {} split labels, {} caption offsets",
                            path, n, p.offsets.size(), p.splits.size(), cap_off.size()));
  if (p.offsets[0] != 0 || p.offsets[n] != p.features.shape[0] || cap_off[0] != 0 ||
      cap_off[n] != static_cast<int64_t>(caps.size()))
    throw Error(fmt::format("'{}': inconsistent pack: offsets end at {}, features have {} rows", path,
                            p.offsets[n], p.features.shape[0]));
  for (size_t i = 0; i < n; ++i)
    if (p.offsets[i + 1] < p.offsets[i] || cap_off[i + 1] < cap_off[i])
      throw Error(fmt::format("'{}': inconsistent pack: offsets decrease at clip {} ('{}')", path, i, p.names[i]));
  p.captions.resize(n);
  for (size_t i = 0; i < n; ++i)
    for (int64_t k = cap_off[i]; k < cap_off[i + 1]; ++k)
      p.captions[i].push_back(parse_caption_line(caps[k], fmt::format("'{}': clip '{}'", path, p.names[i])));
  if (H5Lexists(file, "mean", H5P_DEFAULT) > 0) {
    p.mean.data = read_numeric<float>(c, file, "mean", H5T_NATIVE_FLOAT, 1);
    p.std.data = read_numeric<float>(c, file, "std", H5T_NATIVE_FLOAT, 1);
    p.mean.shape = {static_cast<int64_t>(p.mean.data.size())};
    p.std.shape = {static_cast<int64_t>(p.std.data.size())};
  }
  return p;
}

}  // namespace motion

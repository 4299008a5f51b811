#include "motion/data/h5pack.h"

#include <catch2/catch.hpp>
#include <hdf5.h>

#include <filesystem>
#include <fstream>

#include "motion/core/error.h"
#include "motion/io/npy.h"
#include "test_data.h"

using namespace motion;
using Catch::Matchers::Contains;

namespace {

// A tiny dataset folder: three clips of [n, 5] features, captions, split files and stats.
std::string make_dataset(const std::string& name) {
  const std::string root = bipo_test::temp_dir(name);
  std::filesystem::create_directories(root + "/new_joint_vecs");
  std::filesystem::create_directories(root + "/texts");
  const char* ids[] = {"000001", "000002", "M000001"};
  for (int c = 0; c < 3; ++c) {
    FloatArray f({c + 2, 5});
    for (int64_t i = 0; i < f.numel(); ++i) f.data[i] = 0.25f * i + 10 * c;
    write_npy(root + "/new_joint_vecs/" + ids[c] + ".npy", f);
  }
  { std::ofstream(root + "/texts/000001.txt") << "a person walks left.#a/DET person/NOUN walk/VERB#0.0#0.0\nturns#turn/VERB#1.5#3.0\n"; }
  { std::ofstream(root + "/texts/M000001.txt") << "a person walks right.#a/DET person/NOUN walk/VERB#nan#nan\n"; }
  { std::ofstream(root + "/train.txt") << "000001\nM000001\n"; }
  { std::ofstream(root + "/test.txt") << "000002\n"; }
  { std::ofstream(root + "/all.txt") << "000001\n000002\nM000001\n"; }
  write_npy(root + "/Mean.npy", FloatArray({5}, {1, 2, 3, 4, 5}));
  write_npy(root + "/Std.npy", FloatArray({5}, {1, 1, 2, 2, 3}));
  return root;
}

void set_version_attr(const std::string& path, int v) {
  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  REQUIRE(f >= 0);
  const hid_t a = H5Aopen(f, "version", H5P_DEFAULT);
  REQUIRE(a >= 0);
  H5Awrite(a, H5T_NATIVE_INT, &v);
  H5Aclose(a);
  H5Fclose(f);
}

}  // namespace

TEST_CASE("dataset pack round trip", "[h5pack]") {
  const std::string root = make_dataset("h5pack_rt");
  const Dataset ds(root);
  const std::string path = root + "/pack.h5";
  write_pack(ds, path);
  const auto p = read_pack(path);
  REQUIRE(p.n_clips() == 3);
  CHECK(p.names == std::vector<std::string>{"000001", "000002", "M000001"});
  CHECK(p.splits == std::vector<std::string>{"train", "test", "train"});
  CHECK(p.offsets == std::vector<int64_t>{0, 2, 5, 9});
  CHECK(p.features.shape == Shape{9, 5});
  CHECK(p.feature_dim() == 5);
  CHECK(p.fps == 20.0);
  CHECK(p.source == root);
  for (int64_t i = 0; i < 3; ++i) {
    const auto want = ds.features(p.names[i]);
    CHECK(p.clip(i).shape == want.shape);
    CHECK(p.clip(i).data == want.data);
  }
  REQUIRE(p.captions[0].size() == 2);
  CHECK(p.captions[0][0].text == "a person walks left.");
  CHECK(p.captions[0][1].start == 1.5);
  CHECK(p.captions[1].empty());
  CHECK(p.captions[2][0].tokens == std::vector<std::string>{"a/DET", "person/NOUN", "walk/VERB"});
  CHECK(p.mean.data == std::vector<float>{1, 2, 3, 4, 5});
  CHECK(p.std.data == std::vector<float>{1, 1, 2, 2, 3});
  CHECK(p.split_indices("train") == std::vector<int64_t>{0, 2});
  CHECK(p.split_indices("train_val") == std::vector<int64_t>{0, 2});
  CHECK(p.split_indices("test") == std::vector<int64_t>{1});
  CHECK(p.split_indices("all").size() == 3);
  CHECK_THROWS_WITH(p.split_indices("dev"), Contains("unknown split 'dev'"));

  write_pack(ds, root + "/train.h5", "train");
  CHECK(read_pack(root + "/train.h5").names == std::vector<std::string>{"000001", "M000001"});
}

TEST_CASE("dataset pack rejects unknown versions and other files", "[h5pack][versioning]") {
  const std::string root = make_dataset("h5pack_bad");
  const std::string path = root + "/pack.h5";
  write_pack(Dataset(root), path);
  set_version_attr(path, kPackVersion + 1);
  CHECK_THROWS_WITH(read_pack(path),
                    "'" + path + "': Unsupported dataset pack version " + std::to_string(kPackVersion + 1) + ".");
  CHECK_THROWS_WITH(read_pack(root + "/nope.h5"), "'" + root + "/nope.h5': no such file");
  CHECK_THROWS_WITH(read_pack(root + "/train.txt"), "'" + root + "/train.txt': not an HDF5 file");
}

// Replaces dataset /name of a pack with one of shape `dims` holding `data`, or, with no data,
// one whose data was never written (a corrupt dataspace looks the same to the reader: a large
// shape and little stored data). `dcpl` sets the layout (chunks).
static void replace_dataset(const std::string& path, const char* name, hid_t type, const std::vector<hsize_t>& dims,
                            const void* data = nullptr, hid_t dcpl = H5P_DEFAULT) {
  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  REQUIRE(f >= 0);
  REQUIRE(H5Ldelete(f, name, H5P_DEFAULT) >= 0);
  const hid_t space = H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr);
  const hid_t ds = H5Dcreate2(f, name, type, space, H5P_DEFAULT, dcpl, H5P_DEFAULT);
  REQUIRE(ds >= 0);
  if (data) H5Dwrite(ds, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data);
  H5Dclose(ds);
  H5Sclose(space);
  H5Fclose(f);
}
static void replace_with_unwritten(const std::string& path, const char* name, hid_t type,
                                   const std::vector<hsize_t>& dims) {
  replace_dataset(path, name, type, dims);
}

// Found while fuzzing read_pack (fuzz_h5pack): the reader allocated whatever the dataspace said,
// so a corrupt shape gave std::bad_alloc / std::length_error (or an out-of-memory abort) instead
// of a motion::Error.
TEST_CASE("dataset pack refuses a shape larger than the data the file stores", "[h5pack][fuzz]") {
  const std::string root = make_dataset("h5pack_huge");
  const std::string path = root + "/pack.h5";
  write_pack(Dataset(root), path);
  replace_with_unwritten(path, "features", H5T_NATIVE_FLOAT, {hsize_t{1} << 40, 5});
  CHECK_THROWS_WITH(read_pack(path), "'" + path + "': /features of shape [1099511627776, 5] "
                                     "needs 21990232555520 bytes, the file stores 0 for it");
  write_pack(Dataset(root), path);
  replace_with_unwritten(path, "names", H5T_NATIVE_UINT8, {hsize_t{1} << 40});
  CHECK_THROWS_WITH(read_pack(path), Contains("/names of shape [1099511627776] needs") &&
                                         Contains("the file stores 0 for it"));
  // The same in a version 1 pack, whose names are variable-length strings.
  const std::string v1 = root + "/v1.h5";
  std::filesystem::copy_file(bipo_test::source_dir() + "/tests/data/versioning/dataset_pack_v1.h5", v1);
  hid_t str = H5Tcopy(H5T_C_S1);
  H5Tset_size(str, H5T_VARIABLE);
  replace_with_unwritten(v1, "names", str, {hsize_t{1} << 40});
  H5Tclose(str);
  CHECK_THROWS_WITH(read_pack(v1), Contains("/names of shape [1099511627776] needs") &&
                                       Contains("the file stores 0 for it"));
}

namespace {
// Every attribute of `obj` and of every dataset under it whose type is a variable-length string.
std::vector<std::string> vlen_strings_in(hid_t file) {
  std::vector<std::string> found;
  const auto check_type = [&](hid_t t, const std::string& what) {
    if (H5Tget_class(t) == H5T_STRING && H5Tis_variable_str(t) > 0) found.push_back(what);
  };
  const auto check_attrs = [&](hid_t obj, const std::string& where) {
    H5O_info_t info;
    H5Oget_info2(obj, &info, H5O_INFO_NUM_ATTRS);
    for (hsize_t i = 0; i < info.num_attrs; ++i) {
      const hid_t a = H5Aopen_by_idx(obj, ".", H5_INDEX_NAME, H5_ITER_INC, i, H5P_DEFAULT, H5P_DEFAULT);
      char name[256] = {};
      H5Aget_name(a, sizeof name, name);
      const hid_t t = H5Aget_type(a);
      check_type(t, where + "@" + name);
      H5Tclose(t);
      H5Aclose(a);
    }
  };
  check_attrs(file, "/");
  H5G_info_t g;
  H5Gget_info(file, &g);
  for (hsize_t i = 0; i < g.nlinks; ++i) {
    char name[256] = {};
    H5Lget_name_by_idx(file, ".", H5_INDEX_NAME, H5_ITER_INC, i, name, sizeof name, H5P_DEFAULT);
    const hid_t ds = H5Dopen2(file, name, H5P_DEFAULT);
    const hid_t t = H5Dget_type(ds);
    check_type(t, std::string("/") + name);
    check_attrs(ds, std::string("/") + name);
    H5Tclose(t);
    H5Dclose(ds);
  }
  return found;
}

void replace_attr_with_vlen(const std::string& path, const char* name, const char* value) {
  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  REQUIRE(f >= 0);
  REQUIRE(H5Adelete(f, name) >= 0);
  const hid_t str = H5Tcopy(H5T_C_S1);
  H5Tset_size(str, H5T_VARIABLE);
  const hid_t space = H5Screate(H5S_SCALAR);
  const hid_t a = H5Acreate2(f, name, str, space, H5P_DEFAULT, H5P_DEFAULT);
  REQUIRE(a >= 0);
  H5Awrite(a, str, &value);
  H5Aclose(a);
  H5Sclose(space);
  H5Tclose(str);
  H5Fclose(f);
}
}  // namespace

// libhdf5 1.10 crashes on corrupt variable-length strings (fuzz/README.md), so the current
// version stores none, and the reader reads one only in a version 1 pack.
TEST_CASE("dataset pack stores no variable-length strings and reads them only in version 1",
          "[h5pack][versioning][fuzz]") {
  const std::string root = make_dataset("h5pack_novlen");
  const std::string path = root + "/pack.h5";
  write_pack(Dataset(root), path);
  {
    const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
    REQUIRE(f >= 0);
    CHECK(vlen_strings_in(f).empty());
    H5Fclose(f);
  }
  {  // the version 1 file is the opposite, which is what makes the check above able to fail
    const hid_t f = H5Fopen((bipo_test::source_dir() + "/tests/data/versioning/dataset_pack_v1.h5").c_str(),
                            H5F_ACC_RDONLY, H5P_DEFAULT);
    REQUIRE(f >= 0);
    CHECK(vlen_strings_in(f).size() == 5);  // @magic, @source, /names, /split, /captions
    H5Fclose(f);
  }
  // A current pack whose magic is a variable-length string is refused before it is read.
  replace_attr_with_vlen(path, "magic", "bipo-motion dataset pack");
  CHECK_THROWS_WITH(read_pack(path), "'" + path + "': a version " + std::to_string(kPackVersion) +
                                         " pack whose magic attribute is a variable-length string");
  // ... and so is one whose source is.
  write_pack(Dataset(root), path);
  replace_attr_with_vlen(path, "source", "x");
  CHECK_THROWS_WITH(read_pack(path), "'" + path + "': attribute 'source' is a variable-length string, "
                                     "which only pack version 1 stores");
  // A version 2 string list that is variable-length strings, or floats, is refused by type.
  write_pack(Dataset(root), path);
  hid_t str = H5Tcopy(H5T_C_S1);
  H5Tset_size(str, H5T_VARIABLE);
  replace_with_unwritten(path, "split", str, {3});
  H5Tclose(str);
  CHECK_THROWS_WITH(read_pack(path), "'" + path + "': /split holds string data, expected integer");
  write_pack(Dataset(root), path);
  replace_with_unwritten(path, "offsets", H5T_NATIVE_FLOAT, {4});
  CHECK_THROWS_WITH(read_pack(path), "'" + path + "': /offsets holds float data, expected integer");
  // A version 1 pack relabelled as the current version is refused (its magic is variable-length).
  const std::string v1 = root + "/v1.h5";
  std::filesystem::copy_file(bipo_test::source_dir() + "/tests/data/versioning/dataset_pack_v1.h5", v1,
                             std::filesystem::copy_options::overwrite_existing);
  set_version_attr(v1, kPackVersion);
  CHECK_THROWS_WITH(read_pack(v1), Contains("pack whose magic attribute is a variable-length string"));
}

TEST_CASE("dataset pack refuses a string list without its last NUL and a vector attribute", "[h5pack][fuzz]") {
  const std::string root = make_dataset("h5pack_nul");
  const std::string path = root + "/pack.h5";
  write_pack(Dataset(root), path);
  const uint8_t bytes[] = {'a', 0, 'b', 0, 'c'};
  replace_dataset(path, "names", H5T_NATIVE_UINT8, {sizeof bytes}, bytes);
  {
    const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    REQUIRE(f >= 0);
    // "fps" as 1000 doubles: reading it into one double would overrun the stack.
    REQUIRE(H5Adelete(f, "fps") >= 0);
    const hsize_t k = 1000;
    const hid_t vs = H5Screate_simple(1, &k, nullptr);
    const std::vector<double> v(k, 20.0);
    const hid_t a = H5Acreate2(f, "fps", H5T_NATIVE_DOUBLE, vs, H5P_DEFAULT, H5P_DEFAULT);
    H5Awrite(a, H5T_NATIVE_DOUBLE, v.data());
    H5Aclose(a);
    H5Sclose(vs);
    H5Fclose(f);
  }
  CHECK_THROWS_WITH(read_pack(path), "'" + path + "': attribute 'fps' holds 1000 values, expected 1");
  {
    const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    REQUIRE(H5Adelete(f, "fps") >= 0);
    const double fps = 20;
    const hid_t s1 = H5Screate(H5S_SCALAR);
    const hid_t a = H5Acreate2(f, "fps", H5T_NATIVE_DOUBLE, s1, H5P_DEFAULT, H5P_DEFAULT);
    H5Awrite(a, H5T_NATIVE_DOUBLE, &fps);
    H5Aclose(a);
    H5Sclose(s1);
    H5Fclose(f);
  }
  CHECK_THROWS_WITH(read_pack(path),
                    "'" + path + "': /names: the string list does not end with a NUL byte (5 bytes)");
}

TEST_CASE("dataset pack leaves no file on a bad clip", "[h5pack]") {
  const std::string root = make_dataset("h5pack_nan");
  FloatArray f({2, 5});
  f.data[7] = std::nanf("");
  write_npy(root + "/new_joint_vecs/000002.npy", f);
  CHECK_THROWS_WITH(write_pack(Dataset(root), root + "/pack.h5"),
                    Contains("/new_joint_vecs/000002.npy': non-finite value nan at frame 1"));
  CHECK_FALSE(std::filesystem::exists(root + "/pack.h5"));
  write_npy(root + "/new_joint_vecs/000002.npy", FloatArray({2, 6}));
  CHECK_THROWS_WITH(write_pack(Dataset(root), root + "/pack.h5"), Contains("expected features [N, 5], got (2, 6)"));
}

TEST_CASE("dataset pack version 1 file stays readable", "[h5pack][versioning]") {
  const auto p = read_pack(bipo_test::source_dir() + "/tests/data/versioning/dataset_pack_v1.h5");
  CHECK(p.names == std::vector<std::string>{"000001", "000002", "M000001"});
  CHECK(p.offsets == std::vector<int64_t>{0, 2, 5, 9});
  CHECK(p.clip(2).data[3] == 20.75f);
  CHECK(p.captions[0][1].text == "turns");
}

TEST_CASE("dataset pack version 2 file stays readable", "[h5pack][versioning]") {
  const auto p = read_pack(bipo_test::source_dir() + "/tests/data/versioning/dataset_pack_v2.h5");
  CHECK(p.names == std::vector<std::string>{"000001", "000002", "M000001"});
  CHECK(p.splits == std::vector<std::string>{"train", "test", "train"});
  CHECK(p.offsets == std::vector<int64_t>{0, 2, 5, 9});
  CHECK(p.clip(2).data[3] == 20.75f);
  CHECK(p.captions[0][1].text == "turns");
  CHECK(p.mean.data == std::vector<float>{1, 2, 3, 4, 5});
}

// Writes the current version's file; dataset_pack_v1.h5 was written by the version 1 writer.
TEST_CASE("generate dataset pack version files", "[.generate]") {
  const std::string root = make_dataset("h5pack_gen");
  write_pack(Dataset(root), bipo_test::source_dir() + "/tests/data/versioning/dataset_pack_v" +
                                std::to_string(kPackVersion) + ".h5");
}

TEST_CASE("dataset pack of the HumanML3D samples", "[h5pack][data]") {
  const Dataset ds(bipo_test::data_path("humanml3d-samples"));
  const std::string path = bipo_test::temp_dir("h5pack_samples") + "/samples.h5";
  write_pack(ds, path);
  const auto p = read_pack(path);
  CHECK(p.names == std::vector<std::string>{"011673", "012314", "M010655"});
  CHECK(p.splits == std::vector<std::string>{"test", "train", "train"});
  CHECK(p.features.shape == Shape{199 + 170 + 128, 263});
  CHECK(p.clip(1).data == ds.features("012314").data);
  CHECK(p.mean.shape == Shape{263});
}

// Found by fuzz_h5pack (2026-12-17; the inputs are mutations of our own two-clip seed pack): a
// corrupt layout message claims far more storage than the file has, so the storage check alone
// passed and the reader tried to allocate 44 TB. The claim is now checked against the file size.
TEST_CASE("dataset pack refuses storage larger than the file", "[h5pack][fuzz]") {
  const std::string dir = bipo_test::source_dir() + "/tests/data/h5pack/";
  for (const char* name : {"storage_claims_2e17.h5", "offsets_storage_claims.h5"}) {
    const std::string path = dir + name;
    const auto size = std::filesystem::file_size(path);
    CHECK_THROWS_WITH(read_pack(path), Contains("'" + path + "': /") && Contains(" bytes of storage in a file of " +
                                                                              std::to_string(size) + " bytes"));
  }
}

TEST_CASE("dataset pack refuses chunked datasets", "[h5pack]") {
  const std::string root = make_dataset("h5pack_chunked");
  const std::string path = root + "/pack.h5";
  write_pack(Dataset(root), path);
  const hsize_t chunk = 2;
  const hid_t dcpl = H5Pcreate(H5P_DATASET_CREATE);
  H5Pset_chunk(dcpl, 1, &chunk);
  const int64_t v[4] = {0, 2, 5, 9};
  replace_dataset(path, "offsets", H5T_NATIVE_INT64, {4}, v, dcpl);
  H5Pclose(dcpl);
  CHECK_THROWS_WITH(read_pack(path),
                    "'" + path + "': /offsets is stored in chunks; a dataset pack stores its data contiguously");
}

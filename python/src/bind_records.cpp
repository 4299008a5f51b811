// Records, the record stream and .npy (motion/stream), and HDF5 dataset packs
// (motion/data/h5pack.h).
#include <pybind11/stl.h>

#include <filesystem>

#include "arrays.h"
#include "common.h"
#include "motion/core/record.h"
#include "motion/data/dataset.h"
#include "motion/data/h5pack.h"
#include "motion/io/npy.h"
#include "motion/stream/record_source.h"
#include "motion/stream/record_stream.h"

namespace bipo_py {
namespace {

using motion::Record;
using motion::RecordKind;

py::object json_to_py(const nlohmann::json& j) {
  return py::module_::import("json").attr("loads")(j.dump());
}
nlohmann::json py_to_json(const py::handle& obj, const std::string& what) {
  const std::string text = py::str(py::module_::import("json").attr("dumps")(obj));
  try {
    auto j = nlohmann::json::parse(text);
    if (!j.is_object()) throw motion::Error(what + ": expected a dict, got " + text);
    return j;
  } catch (const nlohmann::json::exception& e) {
    throw motion::Error(what + ": " + e.what());
  }
}

Record make_record(const py::handle& data, const std::string& name, const py::object& kind,
                   double fps, const std::vector<std::string>& captions, const py::object& meta) {
  const py::array a = as_array(data);
  Record r;
  if (kind.is_none()) {
    // The kind from the shape, as a .npy input: [T, J, 3] joints, [T, D] features, integers tokens.
    r = motion::record_from_npy(numpy_to_npy(a, "data"), name, "data");
  } else {
    r.kind = motion::parse_record_kind(py::str(kind));
    r.name = name;
    r.payload = numpy_to_npy(a, "data");
  }
  r.fps = fps;
  r.captions = captions;
  if (!meta.is_none()) r.meta = py_to_json(meta, "meta");
  return r;
}

std::vector<Record> read_all(const py::handle& src, const std::string& split,
                             const std::string& dataset_kind) {
  std::vector<Record> out;
  if (py::isinstance<py::bytes>(src) || py::isinstance<py::bytearray>(src) ||
      py::isinstance<py::memoryview>(src)) {
    const std::string bytes =
        py::module_::import("builtins").attr("bytes")(src).cast<std::string>();
    const auto* p = reinterpret_cast<const uint8_t*>(bytes.data());
    py::gil_scoped_release nogil;
    if (motion::is_record_stream(p, bytes.size()))
      return motion::decode_record_stream(p, bytes.size(), "<bytes>");
    out.push_back(
        motion::record_from_npy(motion::parse_npy(p, bytes.size(), "<bytes>"), "", "<bytes>"));
    return out;
  }
  const std::string path = path_str(src);
  if (path != "-") require_exists(path);
  const RecordKind k = motion::parse_record_kind(dataset_kind);
  py::gil_scoped_release nogil;
  motion::RecordSource source(path, split, k);
  while (auto r = source.next()) out.push_back(std::move(*r));
  return out;
}

std::vector<Record> as_records(const py::handle& obj) {
  std::vector<Record> out;
  if (py::isinstance<Record>(obj)) {
    out.push_back(obj.cast<Record>());
    return out;
  }
  for (const auto& item : py::reinterpret_borrow<py::iterable>(obj))
    out.push_back(item.cast<Record>());
  return out;
}

}  // namespace

void bind_records(py::module_& m) {
  py::class_<Record>(m, "Record",
                     R"(One motion clip as the tools pass it along: kind ("joints" [T, J, 3],
"features" [T, D], "tokens" int32 [6, L], "parts"), name, fps, captions, meta (a dict) and data
(a NumPy array, copied in and out).

    Record(data, name="", kind=None, fps=20.0, captions=[], meta=None)

kind None takes it from the data as a .npy input does: float [T, J, 3] joints, float [T, D]
features, integer [P, L] tokens.)")
      .def(py::init(&make_record), py::arg("data"), py::arg("name") = "",
           py::arg("kind") = py::none(), py::arg("fps") = 20.0,
           py::arg("captions") = std::vector<std::string>{}, py::arg("meta") = py::none())
      .def_readwrite("name", &Record::name)
      .def_readwrite("fps", &Record::fps)
      .def_readwrite("captions", &Record::captions)
      .def_property(
          "kind", [](const Record& r) { return std::string(motion::record_kind_name(r.kind)); },
          [](Record& r, const std::string& k) { r.kind = motion::parse_record_kind(k); })
      .def_property(
          "meta", [](const Record& r) { return json_to_py(r.meta); },
          [](Record& r, const py::object& meta) { r.meta = py_to_json(meta, "meta"); },
          "The JSON metadata as a dict (a copy: assign it back to change it).")
      .def_property(
          "data", [](const Record& r) { return npy_to_numpy(r.payload); },
          [](Record& r, const py::handle& a) { r.payload = numpy_to_npy(as_array(a), "data"); },
          "The payload as a NumPy array (a copy).")
      .def("__repr__", [](const Record& r) {
        return "<bipo_motion.Record " + std::string(motion::record_kind_name(r.kind)) + " '" +
               r.name + "' " + motion::dtype_name(r.payload.dtype) +
               motion::shape_str(r.payload.shape) + ">";
      });

  m.def(
      "read_records", &read_all, py::arg("source"), py::arg("split") = "all",
      py::arg("dataset_kind") = "features",
      R"(Every record of a source, as the tools read their input: a .npy file, a record-stream file, a
HumanML3D-layout dataset folder (the clips of `split`, features or with dataset_kind="joints"
new_joints/, with captions), or bytes holding a stream or a .npy image. Returns a list of Record.
Raises FileNotFoundError for a missing path and ValueError for a corrupt stream or .npy.)");
  m.def(
      "write_records",
      [](const py::handle& path, const py::handle& records) {
        const std::string p = path_str(path);
        std::vector<Record> rs = as_records(records);
        py::gil_scoped_release nogil;
        motion::RecordSink sink(p);
        for (const auto& r : rs) sink.write(r);
        sink.close();
      },
      py::arg("path"), py::arg("records"),
      R"(Writes records to a record-stream file, or to a .npy (exactly one record) by the extension,
atomically. records: a Record or a list of them.)");
  m.def(
      "encode_records",
      [](const py::handle& records) {
        std::vector<uint8_t> bytes;
        {
          std::vector<Record> rs = as_records(records);
          py::gil_scoped_release nogil;
          bytes = motion::encode_record_stream(rs);
        }
        return py::bytes(reinterpret_cast<const char*>(bytes.data()), bytes.size());
      },
      py::arg("records"),
      "A whole record stream (with its end marker) as bytes; read_records(bytes) reads it.");

  m.def(
      "pack_dataset",
      [](const py::handle& folder, const py::handle& path, const std::string& split) {
        const std::string f = path_str(folder), p = path_str(path);
        require_exists(f);
        py::gil_scoped_release nogil;
        const motion::Dataset ds(f);
        motion::write_pack(ds, p, split);
      },
      py::arg("folder"), py::arg("path"), py::arg("split") = "all",
      R"(Packs the clips of `split` of a HumanML3D-layout folder (new_joint_vecs/, texts/, split files,
Mean.npy/Std.npy) into one HDF5 file, as motion-pack (motion/data/h5pack.h).)");
  m.def(
      "read_pack",
      [](const py::handle& path) {
        const std::string p = path_str(path);
        require_exists(p);
        motion::DatasetPack pack;
        {
          py::gil_scoped_release nogil;
          pack = motion::read_pack(p);
        }
        py::dict d;
        d["source"] = pack.source;
        d["fps"] = pack.fps;
        d["names"] = pack.names;
        d["splits"] = pack.splits;
        d["offsets"] = to_numpy(
            motion::Array<int64_t>({static_cast<int64_t>(pack.offsets.size())}, pack.offsets));
        py::list caps;
        for (const auto& cs : pack.captions) {
          py::list l;
          for (const auto& c : cs) l.append(c.text);
          caps.append(l);
        }
        d["captions"] = caps;
        d["features"] = to_numpy(std::move(pack.features));
        d["mean"] = pack.mean.numel() ? py::object(to_numpy(std::move(pack.mean))) : py::none();
        d["std"] = pack.std.numel() ? py::object(to_numpy(std::move(pack.std))) : py::none();
        return d;
      },
      py::arg("path"),
      R"(Reads a pack: a dict with features [R, D] float32, offsets [n + 1] int64 (clip i is rows
offsets[i]:offsets[i+1]), names, splits, captions (lists of sentences), mean/std [D] or None,
fps and source.)");
}

}  // namespace bipo_py

// bipo_motion: the Python module over libmotion, motion_render and libbipo.
#include <pybind11/pybind11.h>

#include <filesystem>

#include "common.h"
#include "motion/core/error.h"

#if BIPO_PYTHON_HAS_MODEL
#include "bipo/error.h"
#endif

namespace bipo_py {

void require_exists(const std::string& path) {
  if (!std::filesystem::exists(path))
    throw MissingFile("'" + path + "': no such file or directory");
}

std::string path_str(const py::handle& obj) {
  return py::str(py::module_::import("os").attr("fspath")(obj));
}

}  // namespace bipo_py

PYBIND11_MODULE(bipo_motion, m) {
  namespace py = pybind11;
  m.doc() =
      "bipo-motion for Python: HumanML3D motion data (features, mirroring, parts, statistics, "
      "records, BVH/GLB, rendering) and the BiPO model (tokenizer, generation, editing), on NumPy "
      "arrays. Every function is the C++ library call the motion-* tools make.";
  m.attr("__version__") = BIPO_VERSION;
  m.attr("with_model") = BIPO_PYTHON_HAS_MODEL;
  // motion::Error and bipo::Error (bad shapes, dtypes, values, corrupt files) -> ValueError.
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const bipo_py::MissingFile& e) {
      PyErr_SetString(PyExc_FileNotFoundError, e.what());
    } catch (const motion::Error& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
#if BIPO_PYTHON_HAS_MODEL
    } catch (const bipo::Error& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
#endif
    }
  });
  bipo_py::bind_core(m);
  bipo_py::bind_records(m);
  bipo_py::bind_interchange(m);
  bipo_py::bind_render(m);
#if BIPO_PYTHON_HAS_MODEL
  bipo_py::bind_model(m);
#endif
}

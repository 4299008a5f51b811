// Shared pieces of the binding files: the error for missing input files and the registration
// functions module.cpp calls.
#pragma once

#include <pybind11/pybind11.h>

#include <stdexcept>
#include <string>

namespace bipo_py {

namespace py = pybind11;

// A missing input file; module.cpp maps it to FileNotFoundError.
class MissingFile : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};
// Throws MissingFile("'<path>': no such file or directory") unless `path` exists.
void require_exists(const std::string& path);
// str or os.PathLike -> str.
std::string path_str(const py::handle& obj);

void bind_core(py::module_& m);
void bind_records(py::module_& m);
void bind_interchange(py::module_& m);
void bind_render(py::module_& m);
void bind_model(py::module_& m);

}  // namespace bipo_py

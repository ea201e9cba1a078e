// _core.load_model_file and the ModelFileError exception.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <string>

#include "bindings/bindings.h"
#include "bindings/numpy_input.h"
#include "io/model_file.h"

namespace tc::bindings {
namespace py = pybind11;

namespace {


py::array stored_array_to_numpy(const StoredArray& array) {
  std::vector<py::ssize_t> shape(array.shape.begin(), array.shape.end());
  if (array.dtype == ArrayDType::kFloat64) {
    py::array_t<double> out(shape);
    std::copy(array.f64.begin(), array.f64.end(), out.mutable_data());
    return std::move(out);
  }
  py::array_t<std::int32_t> out(shape);
  std::copy(array.i32.begin(), array.i32.end(), out.mutable_data());
  return std::move(out);
}

}  // namespace

void bind_model_file(py::module_& m) {
  py::register_exception<ModelFileError>(m, "ModelFileError", PyExc_ValueError);
  m.attr("FORMAT_VERSION") = py::make_tuple(kModelFormatMajor, kModelFormatMinor);

  m.def(
      "load_model_file",
      [](py::object path) {
        const std::string file = to_path(path, "path");
        ModelContainer container;
        {
          py::gil_scoped_release release;
          container = read_model_container(file);
          model_file_from_container(container, file);  // full model checks
        }
        py::dict result;
        for (const auto& [name, array] : container.arrays) {
          result[py::str(name)] = stored_array_to_numpy(array);
        }
        result["manifest"] = py::str(container.manifest_json);
        return result;
      },
      py::arg("path"),
      R"doc(Reads a .tcm model file with the C++ reader and checks it fully
(container and model). Returns a dict mapping each array name of the manifest
to a numpy array (float64 or int32, with the stored shape), plus "manifest":
the manifest JSON text. Raises ModelFileError (a ValueError) whose message is
"<file>: <field>: <what>".)doc");

  m.def(
      "load_model",
      [](py::object path) {
        const std::string file = to_path(path, "path");
        py::gil_scoped_release release;
        return load_model_file(file).model;
      },
      py::arg("path"), "Reads a .tcm model file and returns an LbsModel.");
}

}  // namespace tc::bindings

// Registration functions of the _core module, one per bound area.
#pragma once

#include <pybind11/pybind11.h>

namespace tc::bindings {

void bind_lbs_model(pybind11::module_& m);
void bind_model_file(pybind11::module_& m);
void bind_options(pybind11::module_& m);
void bind_frank_model(pybind11::module_& m);
void bind_adam_model(pybind11::module_& m);
void bind_track(pybind11::module_& m);
void bind_render(pybind11::module_& m);

}  // namespace tc::bindings

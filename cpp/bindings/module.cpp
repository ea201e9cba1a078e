// The totalcapture._core extension module.
#include <pybind11/pybind11.h>

#include "bindings/bindings.h"

PYBIND11_MODULE(_core, m) {
  m.doc() = "totalcapture C++ core: linear blend skinning with analytic Jacobians, .tcm reader";
  tc::bindings::bind_model_file(m);
  tc::bindings::bind_lbs_model(m);
  tc::bindings::bind_options(m);
  tc::bindings::bind_frank_model(m);
  tc::bindings::bind_adam_model(m);
  tc::bindings::bind_track(m);
  tc::bindings::bind_render(m);
}

// _core.FitOptions, IcpOptions and TrackOptions: the C++ options structs, bound from their
// X-lists (solver/fit_options.h, icp_options.h, track_options.h), so that every option's name,
// default and doc live in C++ alone. totalcapture exports them.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <stdexcept>
#include <string>

#include "bindings/bindings.h"
#include "bindings/numpy_input.h"
#include "bindings/option_class.h"
#include "solver/fit_options.h"
#include "solver/icp_options.h"
#include "render/visibility.h"
#include "solver/track_options.h"

namespace tc {

/// Options compare limits by value.
bool operator==(const JointLimit& a, const JointLimit& b) {
  return a.frame == b.frame && a.lower == b.lower && a.upper == b.upper;
}

}  // namespace tc

namespace tc::bindings {

template <>
struct OptionValue<RobustLoss> {
  static py::object to_python(RobustLoss v) { return py::str(robust_loss_name(v)); }
  static RobustLoss from_python(py::handle h, const std::string& where) {
    if (!py::isinstance<py::str>(h)) throw py::type_error(where + ": expected none, huber or cauchy, got " + python_repr(h));
    try {
      return robust_loss_from_name(h.cast<std::string>());
    } catch (const std::invalid_argument&) {
      throw py::value_error(where + ": expected none, huber or cauchy, got \"" + h.cast<std::string>() + "\"");
    }
  }
};

template <>
struct OptionValue<ceres::LinearSolverType> {
  static py::object to_python(ceres::LinearSolverType v) { return py::str(linear_solver_name(v)); }
  static ceres::LinearSolverType from_python(py::handle h, const std::string& where) {
    if (!py::isinstance<py::str>(h)) throw py::type_error(where + ": expected dense, sparse or dense_schur, got " + python_repr(h));
    try {
      return linear_solver_from_name(h.cast<std::string>());
    } catch (const std::invalid_argument& e) {
      throw py::value_error(where + ": " + e.what());
    }
  }
};

template <>
struct OptionValue<PartWeights> {
  static py::object to_python(const PartWeights& v) { return py::make_tuple(v[0], v[1], v[2], v[3]); }
  static PartWeights from_python(py::handle h, const std::string& where) {
    const Float64Array a = to_float64(h, where);
    require_shape(a, {4}, where, "(4,): body, face, left hand, right hand");
    return {a.data()[0], a.data()[1], a.data()[2], a.data()[3]};
  }
};

/// [(block, frames (n, 3, 3), lower (n, 3), upper (n, 3)), ...].
template <>
struct OptionValue<PoseBlockLimits> {
  static py::object to_python(const PoseBlockLimits& limits) {
    py::list out;
    for (const auto& [block, joints] : limits) {
      const py::ssize_t n = static_cast<py::ssize_t>(joints.size());
      py::array_t<double> frames({n, py::ssize_t{3}, py::ssize_t{3}}), lower({n, py::ssize_t{3}}), upper({n, py::ssize_t{3}});
      for (py::ssize_t j = 0; j < n; ++j) {
        for (int r = 0; r < 3; ++r) {
          for (int c = 0; c < 3; ++c) frames.mutable_at(j, r, c) = joints[j].frame(r, c);
          lower.mutable_at(j, r) = joints[j].lower[r];
          upper.mutable_at(j, r) = joints[j].upper[r];
        }
      }
      out.append(py::make_tuple(block, frames, lower, upper));
    }
    return out;
  }
  static PoseBlockLimits from_python(py::handle h, const std::string& where) {
    if (!py::isinstance<py::sequence>(h) || py::isinstance<py::str>(h)) {
      throw py::type_error(where + ": expected a list of (block, frames, lower, upper), got " + python_repr(h));
    }
    PoseBlockLimits limits;
    for (py::handle item : h.cast<py::sequence>()) {
      const py::tuple t = py::tuple(py::reinterpret_borrow<py::object>(item));
      if (t.size() != 4) throw py::value_error(where + ": each entry is (block, frames, lower, upper)");
      const std::string block = t[0].cast<std::string>();
      const std::string at = where + "[" + block + "]";
      const Float64Array frames = to_float64(t[1], at + ".frames");
      const Float64Array lo = to_float64(t[2], at + ".lower");
      const Float64Array hi = to_float64(t[3], at + ".upper");
      if (lo.ndim() != 2) throw py::value_error(at + ".lower: expected (n, 3), got " + shape_text(lo));
      const py::ssize_t n = lo.shape(0);
      require_shape(frames, {n, 3, 3}, at + ".frames");
      require_shape(lo, {n, 3}, at + ".lower");
      require_shape(hi, {n, 3}, at + ".upper");
      std::vector<JointLimit> joints(n);
      for (py::ssize_t j = 0; j < n; ++j) {
        for (int r = 0; r < 3; ++r) {
          for (int c = 0; c < 3; ++c) joints[j].frame(r, c) = frames.data()[9 * j + 3 * r + c];
          joints[j].lower[r] = lo.data()[3 * j + r];
          joints[j].upper[r] = hi.data()[3 * j + r];
        }
      }
      limits.emplace_back(block, std::move(joints));
    }
    return limits;
  }
};

#define TC_BIND_OPTION(type, name, default_value, doc) .option(#name, &Options::name, doc)
// A list mixing plain and nested options: OptionClass::any picks option() or nested() by type.
#define TC_BIND_ANY(type, name, default_value, doc) .any(#name, &Options::name, doc)

void bind_options(py::module_& m) {
  {
    using Options = IcpOptions;
    OptionClass<Options>(m, "IcpOptions", "Options of ICP after the keypoint fit (docs/icp.md).")
        .group("schedule") TC_ICP_SCHEDULE_OPTIONS(TC_BIND_OPTION)
        .group("matching") TC_ICP_MATCHING_OPTIONS(TC_BIND_OPTION)
        .group("weights") TC_ICP_WEIGHT_OPTIONS(TC_BIND_OPTION)
        .group("cloud") TC_ICP_CLOUD_OPTIONS(TC_BIND_OPTION)
        .finish(&check_icp_options);
  }
  {
    using Options = FrankFitOptions;
#define TC_BIND_NESTED(type, name, default_value, doc) .nested(#name, &Options::name, doc)
    OptionClass<Options>(m, "FitOptions",
                         "Options of a per-frame fit (docs/solver.md). Sigmas are the expected noise; a "
                         "residual of one sigma costs 1/2.")
        .group("keypoint noise") TC_FIT_KEYPOINT_NOISE_OPTIONS(TC_BIND_OPTION)
        .group("seams") TC_FIT_SEAM_OPTIONS(TC_BIND_OPTION)
        .group("priors") TC_FIT_PRIOR_OPTIONS(TC_BIND_OPTION)
        .group("stages") TC_FIT_STAGE_OPTIONS(TC_BIND_OPTION)
        .group("warm start") TC_FIT_WARM_START_OPTIONS(TC_BIND_OPTION)
        .group("linear solver") TC_FIT_SOLVER_OPTIONS(TC_BIND_OPTION)
        .group("icp") TC_FIT_ICP_OPTIONS(TC_BIND_NESTED)
        .finish(&check_fit_options);
#undef TC_BIND_NESTED
  }
  {
    using Options = VisibilityOptions;
    OptionClass<Options>(m, "VisibilityOptions",
                         "Options of which vertices a camera sees (render/visibility.h): the z-buffer, the tests, "
                         "the silhouette's rim.")
        .group("raster") TC_VISIBILITY_RASTER_OPTIONS(TC_BIND_OPTION)
        .group("tests") TC_VISIBILITY_TEST_OPTIONS(TC_BIND_OPTION)
        .group("rim") TC_VISIBILITY_RIM_OPTIONS(TC_BIND_OPTION)
        .finish(&check_visibility_options);
  }
  {
    using Options = OpticalFlowOptions;
    OptionClass<Options>(m, "OpticalFlowOptions",
                         "How the tracker measures image motion at the vertices a camera saw (tracking/optical_flow.py; "
                         "docs/tracking.md).")
        .group("method") TC_OPTICAL_FLOW_METHOD_OPTIONS(TC_BIND_OPTION)
        .group("checks") TC_OPTICAL_FLOW_CHECK_OPTIONS(TC_BIND_OPTION)
        .finish(&check_optical_flow_options);
  }
  {
    using Options = ImageInputOptions;
    OptionClass<Options>(m, "ImageInputOptions", "What a capture's videos or image folders may differ by (tracking/camera_frames.py).")
        .group("checks") TC_IMAGE_INPUT_OPTIONS(TC_BIND_OPTION)
        .finish(&check_image_input_options);
  }
  {
    using Options = TrackOptions;
#define TC_BIND_NESTED(type, name, default_value, doc) .nested(#name, &Options::name, doc)
    OptionClass<Options>(m, "TrackOptions",
                         "Options of tracking a sequence (docs/tracking.md): the flow term, visibility, temporal "
                         "smoothness, identity, and the offline refinement. Rates are per second.")
        .group("flow") TC_TRACK_FLOW_OPTIONS(TC_BIND_ANY)
        .group("visibility") TC_TRACK_VISIBILITY_OPTIONS(TC_BIND_NESTED)
        .group("temporal") TC_TRACK_TEMPORAL_OPTIONS(TC_BIND_OPTION)
        .group("identity") TC_TRACK_IDENTITY_OPTIONS(TC_BIND_OPTION)
        .group("refine") TC_TRACK_REFINE_OPTIONS(TC_BIND_OPTION)
        .finish(&check_track_options);
#undef TC_BIND_NESTED
  }
}

#undef TC_BIND_OPTION

}  // namespace tc::bindings

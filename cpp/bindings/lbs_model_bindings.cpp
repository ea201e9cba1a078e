// Python class _core.LbsModel: construction from numpy arrays, forward
// skinning (optionally with the Jacobian) and joint kinematics.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <optional>
#include <sstream>
#include <string>

#include "bindings/bindings.h"
#include "bindings/numpy_input.h"
#include "model/forward_kinematics.h"
#include "model/lbs_model.h"
#include "model/skinning.h"

namespace tc::bindings {
namespace {

constexpr int kMaxThreads = 256;

/// Copies the contents of a checked C-contiguous array into an Eigen object
/// of the same total size.
template <typename EigenType, typename Array>
void copy_into(EigenType* dst, const Array& src, Eigen::Index rows, Eigen::Index cols) {
  using Scalar = typename EigenType::Scalar;
  *dst = Eigen::Map<const Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
      src.data(), rows, cols);
}

LbsModel model_from_arrays(py::object vertices, py::object faces, py::object parents,
                           py::object joints, py::object skin_indptr, py::object skin_joints,
                           py::object skin_weights, py::object identity_basis,
                           py::object identity_joint_basis, py::object expression_basis) {
  const Float64Array v = to_float64(vertices, "vertices");
  require_shape(v, {-1, 3}, "vertices", "(N, 3)");
  const py::ssize_t n = v.shape(0);

  const Int32Array f = to_int32(faces, "faces");
  require_shape(f, {-1, 3}, "faces", "(F, 3)");

  const Int32Array p = to_int32(parents, "parents");
  require_shape(p, {-1}, "parents", "(J,)");
  const py::ssize_t j = p.shape(0);

  const Float64Array jt = to_float64(joints, "joints");
  require_shape(jt, {j, 3}, "joints");

  const Int32Array indptr = to_int32(skin_indptr, "skin_indptr");
  require_shape(indptr, {n + 1}, "skin_indptr");
  const Int32Array sj = to_int32(skin_joints, "skin_joints");
  require_shape(sj, {-1}, "skin_joints", "(nnz,)");
  const py::ssize_t nnz = sj.shape(0);
  const Float64Array sw = to_float64(skin_weights, "skin_weights");
  require_shape(sw, {nnz}, "skin_weights");

  const Float64Array ib = to_float64(identity_basis, "identity_basis");
  require_shape(ib, {n, 3, -1}, "identity_basis", "(" + std::to_string(n) + ", 3, K)");
  const py::ssize_t k = ib.shape(2);
  const Float64Array ijb = to_float64(identity_joint_basis, "identity_joint_basis");
  require_shape(ijb, {j, 3, k}, "identity_joint_basis");
  const Float64Array eb = to_float64(expression_basis, "expression_basis");
  require_shape(eb, {n, 3, -1}, "expression_basis", "(" + std::to_string(n) + ", 3, E)");
  const py::ssize_t e = eb.shape(2);

  LbsModel model;
  copy_into(&model.vertices, v, n, 3);
  copy_into(&model.faces, f, f.shape(0), 3);
  copy_into(&model.parents, p, j, 1);
  copy_into(&model.joints, jt, j, 3);
  copy_into(&model.skin_indptr, indptr, n + 1, 1);
  copy_into(&model.skin_joints, sj, nnz, 1);
  copy_into(&model.skin_weights, sw, nnz, 1);
  copy_into(&model.identity_basis, ib, 3 * n, k);
  copy_into(&model.identity_joint_basis, ijb, 3 * j, k);
  copy_into(&model.expression_basis, eb, 3 * n, e);
  model.validate();  // std::invalid_argument -> ValueError naming the field
  return model;
}

/// A parameter block: None means zeros.
Eigen::VectorXd parameter_block(py::object value, const std::string& name,
                                const std::vector<py::ssize_t>& shape) {
  py::ssize_t size = 1;
  for (auto d : shape) size *= d;
  if (value.is_none()) return Eigen::VectorXd::Zero(size);
  const Float64Array array = to_float64(value, name);
  require_shape(array, shape, name);
  require_finite(array, name);
  return Eigen::Map<const Eigen::VectorXd>(array.data(), size);
}

ModelParameters parse_parameters(const LbsModel& model, py::object pose, py::object identity,
                                 py::object expression, py::object translation) {
  if (pose.is_none()) throw py::value_error("pose: expected an array, got None");
  ModelParameters params;
  params.pose = parameter_block(pose, "pose", {model.num_joints(), 3});
  params.identity = parameter_block(identity, "identity", {model.num_identity()});
  params.expression = parameter_block(expression, "expression", {model.num_expressions()});
  params.translation = parameter_block(translation, "translation", {3});
  return params;
}

/// Keeps the id array alive for as long as the selection is used.
struct ParsedSelection {
  std::optional<Int32Array> ids;
  VertexSelection selection;
};

ParsedSelection parse_vertex_ids(const LbsModel& model, py::object vertex_ids) {
  ParsedSelection parsed;
  if (vertex_ids.is_none()) return parsed;
  parsed.ids = to_int32(vertex_ids, "vertex_ids");
  require_shape(*parsed.ids, {-1}, "vertex_ids", "(n,)");
  parsed.selection =
      VertexSelection::of(parsed.ids->data(), static_cast<std::size_t>(parsed.ids->shape(0)));
  validate_vertex_selection(model, parsed.selection);
  return parsed;
}

int parse_threads(int threads) {
  if (threads < 1 || threads > kMaxThreads) {
    throw py::value_error("threads: expected an integer in [1, " + std::to_string(kMaxThreads) +
                          "], got " + std::to_string(threads));
  }
  return threads;
}

py::array_t<double> forward(const LbsModel& model, py::object pose, py::object identity,
                            py::object expression, py::object translation, py::object vertex_ids,
                            int threads) {
  const ModelParameters params = parse_parameters(model, pose, identity, expression, translation);
  const ParsedSelection ids = parse_vertex_ids(model, vertex_ids);
  threads = parse_threads(threads);
  const auto n = static_cast<py::ssize_t>(ids.selection.size(model));
  py::array_t<double> vertices({n, py::ssize_t{3}});
  double* out = vertices.mutable_data();
  {
    py::gil_scoped_release release;
    const KinematicState state = forward_kinematics(model, params, false);
    skin_vertices_into(model, state, params, ids.selection, out, threads);
  }
  return vertices;
}

py::tuple forward_with_jacobian(const LbsModel& model, py::object pose, py::object identity,
                                py::object expression, py::object translation,
                                py::object vertex_ids, int threads) {
  const ModelParameters params = parse_parameters(model, pose, identity, expression, translation);
  const ParsedSelection ids = parse_vertex_ids(model, vertex_ids);
  threads = parse_threads(threads);
  const auto n = static_cast<py::ssize_t>(ids.selection.size(model));
  py::array_t<double> vertices({n, py::ssize_t{3}});
  py::array_t<double> jacobian({n, py::ssize_t{3}, static_cast<py::ssize_t>(model.num_params())});
  double* out_vertices = vertices.mutable_data();
  double* out_jacobian = jacobian.mutable_data();
  {
    py::gil_scoped_release release;
    const KinematicState state = forward_kinematics(model, params, true);
    skin_vertices_with_jacobian_into(model, state, params, ids.selection, out_vertices,
                                     out_jacobian, threads);
  }
  return py::make_tuple(vertices, jacobian);
}

KinematicState kinematics(const LbsModel& model, py::object pose, py::object identity,
                          py::object translation) {
  const ModelParameters params = parse_parameters(model, pose, identity, py::none(), translation);
  return forward_kinematics(model, params, false);
}

/// A copy of an Eigen row-major buffer as a numpy array of the given shape.
template <typename Scalar>
py::array_t<Scalar> numpy_copy(const Scalar* data, std::vector<py::ssize_t> shape) {
  py::array_t<Scalar> out(shape);
  std::copy(data, data + out.size(), out.mutable_data());
  return out;
}

}  // namespace

void bind_lbs_model(py::module_& m) {
  using py::arg;
  py::class_<LbsModel>(m, "LbsModel", R"doc(
Linear blend skinning model (docs/DESIGN.md). Arrays are copied and checked:
vertices (N,3) f8, faces (F,3) i4, parents (J,) i4, joints (J,3) f8,
skin_indptr (N+1,) i4, skin_joints (nnz,) i4, skin_weights (nnz,) f8,
identity_basis (N,3,K) f8, identity_joint_basis (J,3,K) f8,
expression_basis (N,3,E) f8. Integer inputs convert to float where floats are
expected; non-numeric dtypes, wrong shapes and NaN/inf raise ValueError.
Parameter order of every Jacobian: [pose (3J), identity (K), expression (E),
translation (3)].)doc")
      .def(py::init(&model_from_arrays), arg("vertices"), arg("faces"), arg("parents"),
           arg("joints"), arg("skin_indptr"), arg("skin_joints"), arg("skin_weights"),
           arg("identity_basis"), arg("identity_joint_basis"), arg("expression_basis"))
      .def_property_readonly("num_vertices", &LbsModel::num_vertices)
      .def_property_readonly("num_faces", &LbsModel::num_faces)
      .def_property_readonly("num_joints", &LbsModel::num_joints)
      .def_property_readonly("num_identity", &LbsModel::num_identity)
      .def_property_readonly("num_expressions", &LbsModel::num_expressions)
      .def_property_readonly("num_params", &LbsModel::num_params)
      .def_property_readonly("vertices", [](const LbsModel& s) {
        return numpy_copy(s.vertices.data(), {s.num_vertices(), 3});
      })
      .def_property_readonly("faces", [](const LbsModel& s) {
        return numpy_copy(s.faces.data(), {s.num_faces(), 3});
      })
      .def_property_readonly("parents", [](const LbsModel& s) {
        return numpy_copy(s.parents.data(), {s.num_joints()});
      })
      .def_property_readonly("joints", [](const LbsModel& s) {
        return numpy_copy(s.joints.data(), {s.num_joints(), 3});
      })
      .def_property_readonly("skin_indptr", [](const LbsModel& s) {
        return numpy_copy(s.skin_indptr.data(), {s.skin_indptr.size()});
      })
      .def_property_readonly("skin_joints", [](const LbsModel& s) {
        return numpy_copy(s.skin_joints.data(), {s.skin_joints.size()});
      })
      .def_property_readonly("skin_weights", [](const LbsModel& s) {
        return numpy_copy(s.skin_weights.data(), {s.skin_weights.size()});
      })
      .def_property_readonly("identity_basis", [](const LbsModel& s) {
        return numpy_copy(s.identity_basis.data(), {s.num_vertices(), 3, s.num_identity()});
      })
      .def_property_readonly("identity_joint_basis", [](const LbsModel& s) {
        return numpy_copy(s.identity_joint_basis.data(), {s.num_joints(), 3, s.num_identity()});
      })
      .def_property_readonly("expression_basis", [](const LbsModel& s) {
        return numpy_copy(s.expression_basis.data(), {s.num_vertices(), 3, s.num_expressions()});
      })
      .def("forward", &forward, arg("pose"), arg("identity") = py::none(),
           arg("expression") = py::none(), arg("translation") = py::none(),
           arg("vertex_ids") = py::none(), arg("threads") = 1,
           R"doc(Posed vertices (n, 3) float64: all vertices, or the rows of
`vertex_ids` (1-D integer array, repeats allowed). pose (J, 3) angle-axis,
identity (K,), expression (E,), translation (3,); None means zeros. `threads`
splits the vertices statically over that many threads (bit-identical results
for any count). The GIL is released during the computation.)doc")
      .def("forward_with_jacobian", &forward_with_jacobian, arg("pose"),
           arg("identity") = py::none(), arg("expression") = py::none(),
           arg("translation") = py::none(), arg("vertex_ids") = py::none(), arg("threads") = 1,
           R"doc(As forward(), and the dense Jacobian (n, 3, P) of the posed
vertices with respect to [pose (3J), identity (K), expression (E), translation (3)].)doc")
      .def(
          "joint_positions",
          [](const LbsModel& s, py::object pose, py::object identity, py::object translation) {
            const KinematicState state = kinematics(s, pose, identity, translation);
            py::array_t<double> out({py::ssize_t{s.num_joints()}, py::ssize_t{3}});
            auto view = out.mutable_unchecked<2>();
            for (int j = 0; j < s.num_joints(); ++j) {
              for (int c = 0; c < 3; ++c) view(j, c) = state.positions[j][c];
            }
            return out;
          },
          arg("pose"), arg("identity") = py::none(), arg("translation") = py::none(),
          "World positions c_j (J, 3) of the joints.")
      .def(
          "joint_transforms",
          [](const LbsModel& s, py::object pose, py::object identity, py::object translation) {
            const KinematicState state = kinematics(s, pose, identity, translation);
            py::array_t<double> out(
                {py::ssize_t{s.num_joints()}, py::ssize_t{4}, py::ssize_t{4}});
            auto view = out.mutable_unchecked<3>();
            for (int j = 0; j < s.num_joints(); ++j) {
              const Eigen::Matrix4d t = state.world_transform(j);
              for (int r = 0; r < 4; ++r) {
                for (int c = 0; c < 4; ++c) view(j, r, c) = t(r, c);
              }
            }
            return out;
          },
          arg("pose"), arg("identity") = py::none(), arg("translation") = py::none(),
          "World transforms (J, 4, 4) of the joint frames: [[R_j, c_j], [0, 1]].")
      .def("__repr__", [](const LbsModel& s) {
        std::ostringstream r;
        r << "<totalcapture._core.LbsModel N=" << s.num_vertices() << " J=" << s.num_joints()
          << " K=" << s.num_identity() << " E=" << s.num_expressions() << ">";
        return r.str();
      });
}

}  // namespace tc::bindings

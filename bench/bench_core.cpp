// Micro-benchmark of the C++ core on a synthetic model the size of the real
// body: 13380 vertices, 22 joints, up to 7 influences, K = 20, E = 0.
// Prints the median time of each operation in microseconds. A .tcm file
// given as second argument is benchmarked instead.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "io/model_file.h"
#include "model/forward_kinematics.h"
#include "model/skinning.h"
#include "random_model.h"

namespace {

double median_microseconds(const std::function<void()>& body, int repeats) {
  for (int i = 0; i < 5; ++i) body();  // warm up caches and the allocator
  std::vector<double> times;
  times.reserve(repeats);
  for (int i = 0; i < repeats; ++i) {
    const auto start = std::chrono::steady_clock::now();
    body();
    const auto stop = std::chrono::steady_clock::now();
    times.push_back(std::chrono::duration<double, std::micro>(stop - start).count());
  }
  std::nth_element(times.begin(), times.begin() + repeats / 2, times.end());
  return times[repeats / 2];
}

tc::LbsModel synthetic_body() {
  tc_test::RandomModelSpec spec;
  spec.num_vertices = 13380;
  spec.parents = tc_test::body_like_parents();
  spec.max_influences = 7;
  spec.num_identity = 20;
  spec.num_expressions = 0;
  spec.num_faces = 26756;
  tc::LbsModel model = tc_test::make_random_model(spec, 42);
  model.validate();
  return model;
}

}  // namespace

// usage: bench_core [REPEATS] [MODEL.tcm]   (default: 301 repeats, synthetic body)
int main(int argc, char** argv) {
  const int repeats = argc > 1 ? std::max(1, std::atoi(argv[1])) : 301;
  const tc::LbsModel model = argc > 2 ? tc::load_model_file(argv[2]).model : synthetic_body();
  if (argc > 2) std::printf("model file: %s\n", argv[2]);
  std::mt19937 rng(7);
  const tc::ModelParameters params = tc_test::random_parameters(model, 0.5, rng);

  std::vector<std::int32_t> ids;
  for (int i = 0; i < 500; ++i) ids.push_back(static_cast<std::int32_t>(rng() % model.num_vertices()));
  const tc::VertexSelection chosen = tc::VertexSelection::of(ids);

  std::printf("bench_core: N=%d J=%d K=%d E=%d P=%d nnz=%ld (%.2f influences/vertex), %d repeats\n",
              model.num_vertices(), model.num_joints(), model.num_identity(),
              model.num_expressions(), model.num_params(),
              static_cast<long>(model.skin_weights.size()),
              static_cast<double>(model.skin_weights.size()) / model.num_vertices(), repeats);

  std::vector<double> vertices(3 * model.num_vertices());
  std::vector<double> jacobian(3 * ids.size() * model.num_params());
  double sink = 0.0;

  const double fk = median_microseconds(
      [&] { sink += tc::forward_kinematics(model, params, false).positions[5][0]; }, repeats);
  const double fk_d = median_microseconds(
      [&] { sink += tc::forward_kinematics(model, params, true).positions[5][0]; }, repeats);
  auto posed = [&](int threads) {
    return median_microseconds(
        [&] {
          const tc::KinematicState state = tc::forward_kinematics(model, params, false);
          tc::skin_vertices_into(model, state, params, tc::VertexSelection::all(), vertices.data(),
                                 threads);
          sink += vertices[7];
        },
        repeats);
  };
  auto jac = [&](int threads) {
    return median_microseconds(
        [&] {
          const tc::KinematicState state = tc::forward_kinematics(model, params, true);
          tc::skin_vertices_with_jacobian_into(model, state, params, chosen, vertices.data(),
                                               jacobian.data(), threads);
          sink += jacobian[11];
        },
        repeats);
  };
  const double posed_body = posed(1);
  const double posed_body_2 = posed(2);
  const double jac_500 = jac(1);
  const double jac_500_2 = jac(2);
  const double posed_500 = median_microseconds(
      [&] {
        const tc::KinematicState state = tc::forward_kinematics(model, params, false);
        tc::skin_vertices_into(model, state, params, chosen, vertices.data(), 1);
        sink += vertices[7];
      },
      repeats);
  std::vector<double> rest(3 * model.num_vertices());
  tc::rest_shape_into(model, params, tc::VertexSelection::all(), rest.data(), 1);
  const double blend_only = median_microseconds(
      [&] {
        tc::rest_shape_into(model, params, tc::VertexSelection::all(), rest.data(), 1);
        sink += rest[4];
      },
      repeats);
  const double posed_from_rest = median_microseconds(
      [&] {
        const tc::KinematicState state = tc::forward_kinematics(model, params, false);
        tc::skin_rest_shape_into(model, state, rest.data(), tc::VertexSelection::all(),
                                 vertices.data(), 1);
        sink += vertices[7];
      },
      repeats);
  const double jac_all = median_microseconds(
      [&] { sink += tc::posed_vertices_with_jacobian(model, params, tc::VertexSelection::all(), 1).jacobian(5, 5); },
      std::max(1, repeats / 10));

  std::printf("forward kinematics                         %9.1f us\n", fk);
  std::printf("forward kinematics + derivatives           %9.1f us\n", fk_d);
  std::printf("posed body, all vertices, 1 thread         %9.1f us   (target <= 500, aim 200)\n", posed_body);
  std::printf("posed body, all vertices, 2 threads        %9.1f us\n", posed_body_2);
  std::printf("  of which rest-shape blend (v0 + B phi)   %9.1f us\n", blend_only);
  std::printf("posed body from precomputed rest shape     %9.1f us   (fixed identity)\n", posed_from_rest);
  std::printf("posed 500 vertices, 1 thread               %9.1f us\n", posed_500);
  std::printf("jacobian, 500 vertices, 1 thread           %9.1f us   (target <= 200)\n", jac_500);
  std::printf("jacobian, 500 vertices, 2 threads          %9.1f us\n", jac_500_2);
  std::printf("jacobian, all vertices, 1 thread (alloc)   %9.1f us\n", jac_all);
  std::printf("(checksum %g)\n", sink);
  return 0;
}

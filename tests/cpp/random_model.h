// Random but well-formed LBS models for tests and benchmarks.
#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include "model/lbs_model.h"

namespace tc_test {

struct RandomModelSpec {
  int num_vertices = 200;
  /// Joint tree; when empty a random branching tree of `num_joints` is made.
  std::vector<int> parents;
  int num_joints = 8;
  int max_influences = 4;
  int num_identity = 5;
  int num_expressions = 3;
  int num_faces = 300;
};

/// Deterministic for a given spec and seed.
tc::LbsModel make_random_model(const RandomModelSpec& spec, std::uint32_t seed);

/// A 22-joint tree shaped like a human body (pelvis, legs, spine, arms, head).
std::vector<int> body_like_parents();

/// Random parameters: pose angles ~ N(0, pose_scale), identity / expression
/// ~ N(0, 1), translation ~ N(0, 0.5).
tc::ModelParameters random_parameters(const tc::LbsModel& model, double pose_scale,
                                      std::mt19937& rng);

}  // namespace tc_test

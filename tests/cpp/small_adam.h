// A small Adam (tc::AdamModel) for the solver tests, made from the small Frank of small_frank.h
// the way model/builder/adam_template.py makes the real one from Frank: Frank's unified mesh at
// rest, one joint tree (the body's joints, then the jaw and eyes under the head, then each hand's
// fingers under its wrist), weights through the blending matrix with each part root's share on
// the body joints it rides on, the face's expressions, Frank's keypoint conventions and joint
// limits; and a few identity components (smooth displacement fields that move the joints with the
// surface), as the PCA of registered people would give.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "model/adam_model.h"
#include "solver/keypoint_set.h"

namespace tc_test {

/// Deterministic; Frank's unified vertices, 55 - 30 + 30 joints (as small Frank's tree).
tc::AdamModel make_small_adam();
/// One shared, finalized instance.
std::shared_ptr<const tc::AdamModel> small_adam();

/// The model's keypoints of every convention at `params`, every one seen: noiseless fit input.
std::vector<tc::KeypointSet> adam_keypoints_at(const tc::AdamModel& model, const Eigen::VectorXd& params);

/// A plausible person: each pose component within its limits and +-spread rad, the root turned
/// by `root`, identity ~ N(0, 0.5^2), expressions in [0.1, 0.9], the given translation.
Eigen::VectorXd plausible_adam_params(const tc::AdamModel& model, std::uint32_t seed, double spread,
                                      const Eigen::Vector3d& root, const Eigen::Vector3d& translation);

}  // namespace tc_test

#include "solver/frank_priors.h"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <memory>

#include "costs/expression_prior_error_function.h"
#include "costs/identity_prior_error_function.h"
#include "costs/joint_limit_error_function.h"
#include "costs/linear_prior_error_function.h"
#include "costs/parameter_prior.h"
#include "costs/pose_prior_error_function.h"

namespace tc {
namespace {

constexpr const char* kIdentityBlocks[] = {"body_identity", "face_identity", "hand_identity", "identity"};

std::shared_ptr<ceres::CostFunction> pull(int size, double sigma) {
  return std::make_shared<PosePriorErrorFunction>(size, PosePriorErrorFunction::uniform(size, 1.0 / sigma, -1e9, 1e9, 0.0));
}

/// A linear prior row on one axis of a joint of a pose block: (axis . theta_joint) / sigma.
LinearPriorErrorFunction::Row axis_row(int joint, const Eigen::Vector3d& axis, double sigma) {
  LinearPriorErrorFunction::Row row;
  for (int k = 0; k < 3; ++k) row.emplace_back(3 * joint + k, axis[k] / sigma);
  return row;
}

bool is_hand_block(const std::string& block) { return block == "left_hand_pose" || block == "right_hand_pose"; }

/// FitOptions.limits against the model: each entry a pose block of the model, one limit per joint,
/// finite frames, lower <= upper (infinite bounds are no limit).
void check_given_limits(const FitModel& model, const PoseBlockLimits& limits) {
  for (const auto& [block, joints] : limits) {
    const std::string at = "FitOptions.limits[" + block + "]";
    const auto b = std::find_if(model.blocks().begin(), model.blocks().end(),
                                [&](const ParameterBlock& p) { return p.name == block; });
    if (b == model.blocks().end() || block.size() < 5 || block.compare(block.size() - 5, 5, "_pose") != 0) {
      throw std::invalid_argument(at + ": not a pose block of the model");
    }
    if (3 * static_cast<int>(joints.size()) != b->size) {
      throw std::invalid_argument(at + ": expected " + std::to_string(b->size / 3) + " joints, got " +
                                  std::to_string(joints.size()));
    }
    for (const JointLimit& l : joints) {
      if (!l.frame.allFinite()) throw std::invalid_argument(at + ".frames: not finite");
      if (l.lower.hasNaN() || l.upper.hasNaN() || (l.lower.array() > l.upper.array()).any()) {
        throw std::invalid_argument(at + ": expected lower <= upper (no NaN)");
      }
    }
  }
}

/// The model's own joint limits (from its file) unless the options give others.
PoseBlockLimits joint_limits(const FitModel& model, const FrankFitOptions& o) {
  PoseBlockLimits limits = o.limits;
  check_given_limits(model, limits);
  if (!limits.empty()) return limits;
  for (const FitModel::BlockLimits& bl : model.limits) {
    std::vector<JointLimit> joints(bl.lower.size() / 3);
    for (std::size_t j = 0; j < joints.size(); ++j) {
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) joints[j].frame(r, c) = bl.frames[9 * j + 3 * r + c];
        joints[j].lower[r] = bl.lower[3 * j + r];
        joints[j].upper[r] = bl.upper[3 * j + r];
      }
    }
    limits.emplace_back(bl.block, std::move(joints));
  }
  return limits;
}

/// Each axis of a body joint (in its joint-limit frame) spreads by body_pose_range_fraction of its
/// range of motion (the shoulder swings more than the spine); an axis without finite limits keeps
/// body_pose_sigma_rad, a (nearly) locked one 1 mrad; the root has no pull. No limits: a uniform pull.
void add_body_pose_prior(const FitModel& model, const PoseBlockLimits& limits, const FrankFitOptions& o,
                         FrameTerms* terms) {
  const int size = model.block("body_pose").size;
  std::vector<LinearPriorErrorFunction::Row> rows;
  for (const auto& lim : limits) {
    if (o.body_pose_range_fraction <= 0 || lim.first != "body_pose" || 3 * static_cast<int>(lim.second.size()) != size) {
      continue;
    }
    for (std::size_t j = 1; j < lim.second.size(); ++j) {  // joint 0, the root: no pull
      const JointLimit& jl = lim.second[j];
      for (int a = 0; a < 3; ++a) {
        const double range = jl.upper[a] - jl.lower[a];
        const double sigma = std::isfinite(range) && range < 1e3 ? std::max(o.body_pose_range_fraction * range, 1e-3)
                                                                 : o.body_pose_sigma_rad;
        rows.push_back(axis_row(static_cast<int>(j), jl.frame.col(a), sigma));
      }
    }
  }
  if (rows.empty()) {
    PosePriorSpec spec = PosePriorErrorFunction::uniform(size, 1.0 / o.body_pose_sigma_rad, -1e9, 1e9, 0.0);
    spec.pull_weight.head(3).setZero();  // the root's rotation is where the person faces
    terms->priors.push_back({"body_pose_prior", "body_pose", std::make_shared<PosePriorErrorFunction>(size, spec)});
  } else {
    terms->priors.push_back({"body_pose_prior", "body_pose", std::make_shared<LinearPriorErrorFunction>(size, rows, 1.0)});
  }
}

/// The jaw and eyes pulled to rest; the hands to a relaxed hand, so that a finger whose last
/// keypoints are missing curls like a hand at ease rather than pointing straight out.
void add_part_pose_priors(const FitModel& model, const FrankFitOptions& o, FrameTerms* terms) {
  terms->priors.push_back({"face_pose_prior", "face_pose", pull(model.block("face_pose").size, o.face_pose_sigma_rad)});
  for (const char* hand : {"left_hand_pose", "right_hand_pose"}) {
    const int size = model.block(hand).size;
    PosePriorSpec spec = PosePriorErrorFunction::uniform(size, 1.0 / o.hand_pose_sigma_rad, -1e9, 1e9, 0.0);
    spec.neutral = relaxed_hand(model, hand, o.hand_rest_curl);
    terms->priors.push_back({std::string(hand) + "_prior", hand, std::make_shared<PosePriorErrorFunction>(size, spec)});
  }
}

void add_limit_priors(const PoseBlockLimits& limits, const FrankFitOptions& o, FrameTerms* terms) {
  for (const auto& lim : limits) {
    terms->priors.push_back(
        {lim.first + "_limits", lim.first, std::make_shared<JointLimitErrorFunction>(lim.second, 1.0 / o.limit_sigma_rad)});
  }
}

/// The last joint of each finger (not the thumb) bends like finger_coupling_ratio x the middle
/// one, along the flexion axes of the joint-limit frames.
void add_finger_coupling(const FitModel& model, const FrankFitOptions& o, FrameTerms* terms) {
  if (!(o.finger_coupling_sigma_rad > 0)) return;
  for (const FitModel::BlockLimits& bl : model.limits) {
    if (!is_hand_block(bl.block)) continue;
    std::vector<LinearPriorErrorFunction::Row> rows;
    const int fingers = static_cast<int>(bl.lower.size() / 9);
    for (int f = 1; f < fingers; ++f) {  // finger 0 is the thumb
      const int pip = 3 * f + 1, dip = 3 * f + 2;
      LinearPriorErrorFunction::Row row;
      for (int k = 0; k < 3; ++k) {
        row.emplace_back(3 * dip + k, bl.axis(dip, 0)[k]);
        row.emplace_back(3 * pip + k, -o.finger_coupling_ratio * bl.axis(pip, 0)[k]);
      }
      rows.push_back(std::move(row));
    }
    if (rows.empty()) continue;
    terms->priors.push_back({bl.block + "_coupling", bl.block,
                             std::make_shared<LinearPriorErrorFunction>(model.block(bl.block).size, rows,
                                                                        1.0 / o.finger_coupling_sigma_rad)});
  }
}

/// The middle and last finger joints are hinges: their two off-axis joint-limit axes are pulled
/// to 0 with hand_hinge_range_fraction of that half-range, so noisy keypoints do not twist them.
/// The knuckles (the thumb's base too) keep their sideways freedom.
void add_finger_hinges(const FitModel& model, const FrankFitOptions& o, FrameTerms* terms) {
  if (!(o.hand_hinge_range_fraction > 0)) return;
  for (const FitModel::BlockLimits& bl : model.limits) {
    if (!is_hand_block(bl.block)) continue;
    std::vector<LinearPriorErrorFunction::Row> rows;
    for (std::size_t j = 0; j < bl.lower.size() / 3; ++j) {
      if (j % 3 == 0) continue;  // a knuckle: two axes of its own
      for (int a = 1; a < 3; ++a) {
        const double sigma = o.hand_hinge_range_fraction * 0.5 * (bl.upper[3 * j + a] - bl.lower[3 * j + a]);
        if (!(sigma > 0) || !std::isfinite(sigma) || sigma > 1e3) continue;  // no finite off-axis range
        rows.push_back(axis_row(static_cast<int>(j), bl.axis(j, a), sigma));
      }
    }
    if (rows.empty()) continue;
    terms->priors.push_back(
        {bl.block + "_hinges", bl.block, std::make_shared<LinearPriorErrorFunction>(model.block(bl.block).size, rows, 1.0)});
  }
}

/// Standard-normal identities; expressions pulled to neutral and kept in [0, 1].
void add_shape_priors(const FitModel& model, const FrankFitOptions& o, FrameTerms* terms) {
  for (const char* id : kIdentityBlocks) {
    if (!model.has_block(id)) continue;
    terms->priors.push_back({std::string(id) + "_prior", id,
                             std::make_shared<IdentityPriorErrorFunction>(model.block(id).size, 1.0 / o.identity_sigma)});
  }
  terms->priors.push_back({"expression_prior", "expression",
                           std::make_shared<ExpressionPriorErrorFunction>(model.block("expression").size,
                                                                          1.0 / o.expression_sigma,
                                                                          o.expression_bound_weight, 0.0, 1.0)});
}

}  // namespace

bool is_identity_block(const std::string& name) {
  return std::find(std::begin(kIdentityBlocks), std::end(kIdentityBlocks), name) != std::end(kIdentityBlocks);
}

Eigen::VectorXd relaxed_hand(const FitModel& model, const std::string& block, double curl) {
  const int size = model.block(block).size;
  Eigen::VectorXd pose = Eigen::VectorXd::Zero(size);
  for (const FitModel::BlockLimits& bl : model.limits) {
    if (bl.block != block || static_cast<int>(bl.lower.size()) != size) continue;
    for (int j = 0; j < size / 3; ++j) {
      const double lo = bl.lower[3 * j], hi = bl.upper[3 * j];
      if (!(std::abs(lo) < 1e3 && std::abs(hi) < 1e3)) continue;  // unbounded: no relaxed angle
      const double flex = lo + curl * (hi - lo);
      pose.segment<3>(3 * j) = bl.axis(j, 0) * flex;
    }
  }
  return pose;
}

void add_frank_priors(const FitModel& model, const FrankFitOptions& o, FrameTerms* terms) {
  const PoseBlockLimits limits = joint_limits(model, o);
  add_body_pose_prior(model, limits, o, terms);
  add_part_pose_priors(model, o, terms);
  add_limit_priors(limits, o, terms);
  add_finger_coupling(model, o, terms);
  add_finger_hinges(model, o, terms);
  add_shape_priors(model, o, terms);
}

void add_temporal_priors(const FitModel& model, const Eigen::VectorXd& previous, const FrankFitOptions& o,
                         FrameTerms* terms) {
  if (previous.size() != model.num_params() || !previous.allFinite()) {
    throw std::invalid_argument("initial: expected " + std::to_string(model.num_params()) +
                                " finite parameters (the previous frame's) for a warm start");
  }
  for (const ParameterBlock& b : model.blocks()) {
    const bool pose = b.name.size() > 5 && b.name.compare(b.name.size() - 5, 5, "_pose") == 0;
    const double sigma = pose ? o.temporal_pose_sigma_rad : b.name == "expression" ? o.temporal_expression_sigma : 0.0;
    if (!(sigma > 0.0)) continue;
    std::vector<ComponentPrior> components(static_cast<std::size_t>(b.size));
    for (int i = 0; i < b.size; ++i) {
      components[i].target = previous[b.offset + i];
      components[i].pull_weight = 1.0 / sigma;
    }
    terms->priors.push_back({"temporal_" + b.name, b.name, std::make_shared<ParameterPriorErrorFunction>(components)});
  }
}

}  // namespace tc

#include "solver/closed_form_start.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Geometry>

#include "model/rotation.h"
#include "solver/rigid_fit.h"

namespace tc {
namespace {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

constexpr const char* kFingers[] = {"thumb", "index", "middle", "ring", "pinky"};
constexpr const char* kLimbs[][2] = {{"upperarm_l", "lowerarm_l"}, {"lowerarm_l", "hand_l"}, {"upperarm_r", "lowerarm_r"},
                                     {"lowerarm_r", "hand_r"},     {"thigh_l", "calf_l"},     {"calf_l", "foot_l"},
                                     {"thigh_r", "calf_r"},         {"calf_r", "foot_r"}};

Mat3 aim(const Vec3& a, const Vec3& b) {
  const Vec3 an = a.normalized(), bn = b.normalized();
  const Vec3 axis = an.cross(bn);
  const double s = axis.norm();
  if (s < 1e-9) return Mat3::Identity();
  return Eigen::AngleAxisd(std::atan2(s, an.dot(bn)), axis / s).toRotationMatrix();
}

// Angle of the turn about the unit `axis` that takes a's projection normal to it to b's.
double angle_about(const Vec3& a, const Vec3& b, const Vec3& axis) {
  const Vec3 ap = a - a.dot(axis) * axis, bp = b - b.dot(axis) * axis;
  return std::atan2(axis.dot(ap.cross(bp)), ap.dot(bp));
}

// The part of rotation r that turns about the unit `axis` (swing-twist split), in (-pi, pi].
double twist_about(const Mat3& r, const Vec3& axis) {
  const Eigen::Quaterniond q(r);
  double t = 2.0 * std::atan2(q.vec().dot(axis), q.w());
  if (t > M_PI) t -= 2.0 * M_PI;
  if (t <= -M_PI) t += 2.0 * M_PI;
  return t;
}

Mat3 turn(const Vec3& axis, double angle) { return Eigen::AngleAxisd(angle, axis).toRotationMatrix(); }

// Two-bone inverse kinematics for an arm: the upper arm turns about its own bone until the wrist
// lies on the elbow's hinge circle, and the forearm bends about the hinge alone (aimed by the
// shortest arc, the forearm would bend sideways, which no elbow does: docs/solver.md).
// `hinge` is the elbow's flexion axis, `bend_lo`..`bend_hi` its range (radians, about `hinge`);
// d the upper arm's and f0 the forearm's rest direction; t the wrist's direction from the elbow
// in the aimed upper arm's frame. Returns the upper arm's extra twist and the elbow's bend.
std::pair<double, double> arm_ik(const Vec3& d, const Vec3& f0, const Vec3& hinge, const Vec3& t, double bend_lo,
                                 double bend_hi) {
  // Twisting the upper arm by phi turns t by -phi about d; the wrist is on the hinge circle when
  // (R(d, -phi) t) . h = f0 . h, i.e. A cos(phi) + B sin(phi) = D.
  const double dt = d.dot(t), dh = d.dot(hinge);
  const double A = t.dot(hinge) - dt * dh, B = -d.cross(t).dot(hinge), D = f0.dot(hinge) - dt * dh;
  const double R = std::hypot(A, B), base = std::atan2(B, A);
  std::vector<double> candidates;
  if (R < 1e-9) {
    candidates = {0.0};
  } else if (std::abs(D) >= R) {
    candidates = {D > 0 ? base : base + M_PI};  // out of reach: as close to the circle as it goes
  } else {
    candidates = {base + std::acos(D / R), base - std::acos(D / R)};
  }
  double best_phi = 0.0, best_bend = 0.0, best_score = 1e300;
  for (double phi : candidates) {
    phi = std::remainder(phi, 2.0 * M_PI);
    const double bend = angle_about(f0, turn(d, -phi) * t, hinge);
    const double outside = std::max(0.0, bend_lo - bend) + std::max(0.0, bend - bend_hi) +
                           std::max(0.0, std::abs(phi) - M_PI / 2);  // and an upper arm twist within +-90 degrees
    const double score = 10.0 * outside + std::abs(phi);  // a bend the elbow can make, then the least twist
    if (score < best_score) {
      best_score = score;
      best_phi = phi;
      best_bend = bend;
    }
  }
  return {best_phi, best_bend};
}

Vec3 log_rotation(const Mat3& r) {
  const Eigen::AngleAxisd aa(r);
  return aa.angle() * aa.axis();
}

// Rotation R and translation t minimising |R src + t - dst|^2 (unweighted).
void kabsch(const std::vector<Vec3>& src, const std::vector<Vec3>& dst, Mat3* r, Vec3* t) {
  const RigidFit fit = fit_rigid(src, dst, std::vector<double>(src.size(), 1.0));
  *r = fit.rotation;
  *t = fit.translation();
}

// The frame's named joints and fingertips: rest positions (the model at zero) and observed ones
// (averaged over the sets that see them). A name is in both maps or in neither.
struct Joints {
  std::map<std::string, Vec3> rest, obs;
  bool seen(const std::string& name) const { return obs.count(name) > 0; }
};

// Adds the named keypoints `s` sees: their rest positions, and their targets to `obs` (summed).
void add_seen_keypoints(const FitModel& model, const KeypointSet& s, const Eigen::VectorXd& zero, Joints* joints,
                        std::map<std::string, int>* count) {
  const FitModel::KeypointConvention* conv = model.convention(s.name);
  if (conv == nullptr || conv->joints.empty()) return;
  std::map<std::string, Vec3>& rest = joints->rest;
  std::map<std::string, Vec3>& obs = joints->obs;
  const std::vector<std::int32_t> support = s.regressor.support();
  std::vector<double> pos(3 * support.size());
  model.evaluate(zero.data(), support, pos.data(), nullptr);
  std::map<std::int32_t, int> at;
  for (std::size_t i = 0; i < support.size(); ++i) at[support[i]] = static_cast<int>(i);
  const std::string side = s.name == "hand21_right" ? "r" : "l";
  for (int k = 0; k < s.regressor.num_keypoints(); ++k) {
    std::string name = conv->joints[k];
    if (name.empty() || !(s.confidences[k] > 0) || !s.targets.row(k).allFinite()) continue;
    if (name.rfind("tip:", 0) == 0) name = name.substr(4) + "_tip_" + side;
    Vec3 r = Vec3::Zero();
    for (int e = s.regressor.row_begin[k]; e < s.regressor.row_begin[k + 1]; ++e) {
      r += s.regressor.weights[e] * Vec3(pos.data() + 3 * at[s.regressor.point_ids[e]]);
    }
    rest[name] = r;
    obs[name] = (obs.count(name) ? obs[name] : Vec3::Zero()) + s.targets.row(k).transpose();
    ++(*count)[name];
  }
}

// Rest and observed positions of every named joint / fingertip the frame sees.
Joints gather_joints(const FitModel& model, const std::vector<KeypointSet>& sets) {
  Joints joints;
  std::map<std::string, int> count;
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(model.num_params());
  for (const KeypointSet& s : sets) add_seen_keypoints(model, s, zero, &joints, &count);
  for (auto& kv : joints.obs) kv.second /= count[kv.first];
  return joints;
}

// The body's joint rotations as they are decided, parent before child: local (pose, angle-axis)
// and world; a joint not yet `known` is at rest under its parent.
struct BodyPose {
  const LbsModel& body;
  const std::vector<std::string>& names;
  int nj;
  std::vector<Vec3> pose;
  std::vector<Mat3> world;
  std::vector<bool> known;

  explicit BodyPose(const FitModel& model)
      : body(model.skeleton()),
        names(model.skeleton_joint_names()),
        nj(model.block("body_pose").size / 3),
        pose(nj, Vec3::Zero()),
        world(nj),
        known(nj, false) {}

  int index(const std::string& n) const {
    return static_cast<int>(std::find(names.begin(), names.end(), n) - names.begin());
  }
  Mat3 world_of(int j) {
    if (!known[j]) {
      world[j] = world_of(body.parents[j]) * rotation_from_angle_axis(pose[j]);
      known[j] = true;
    }
    return world[j];
  }
  void set(int j, const Mat3& local, const Mat3& w) {
    pose[j] = log_rotation(local);
    world[j] = w;
    known[j] = true;
  }
};

// The root's rotation from the torso joints (shoulders, hips) by Kabsch, and the translation that
// goes with it; false when fewer than 3 of them are seen.
bool place_torso(const Joints& joints, BodyPose* p, Vec3* translation) {
  std::vector<Vec3> src, dst;
  for (const char* j : {"upperarm_l", "upperarm_r", "thigh_l", "thigh_r"}) {
    if (joints.seen(j)) {
      src.push_back(joints.rest.at(j));
      dst.push_back(joints.obs.at(j));
    }
  }
  if (src.size() < 3) return false;
  Mat3 r0;
  Vec3 t;
  kabsch(src, dst, &r0, &t);
  p->set(0, r0, r0);
  const Vec3 root = p->body.joints.row(0).transpose();
  *translation = t + r0 * root - root;
  return true;
}

// The body's joint limits when the model has them for every joint (else none).
const FitModel::BlockLimits* body_limits(const FitModel& model, int nj) {
  const FitModel::BlockLimits* limits = model.limits_of("body_pose");
  if (limits != nullptr && static_cast<int>(limits->lower.size()) != 3 * nj) return nullptr;
  return limits;
}

// The arm whose upper arm joint j was just aimed (`local` under its parent's world `wp`): the
// upper arm twists and the elbow bends about its hinge (arm_ik). Elbow hinges come from the body's
// joint limits: the forearm's third axis is minus its flexion axis, and its range there, negated,
// the bend (docs/DESIGN.md, model/joint_limits.py).
void bend_arm(const Joints& joints, const FitModel::BlockLimits& limits, const std::string& upper,
              const std::string& elbow, int j, const Mat3& wp, const Mat3& local, BodyPose* p) {
  const std::string wrist = "hand_" + upper.substr(upper.size() - 1);
  const int l = p->index(elbow);
  if (l >= p->nj || !joints.seen(wrist)) return;
  const std::map<std::string, Vec3>& rest = joints.rest;
  const std::map<std::string, Vec3>& obs = joints.obs;
  const Vec3 d = (rest.at(elbow) - rest.at(upper)).normalized(), f0 = (rest.at(wrist) - rest.at(elbow)).normalized();
  const Vec3 hinge = -limits.axis(static_cast<std::size_t>(l), 2).normalized();
  const Vec3 t = p->world[j].transpose() * (obs.at(wrist) - obs.at(elbow));
  if (t.norm() < 1e-9) return;
  const auto [phi, bend] = arm_ik(d, f0, hinge, t.normalized(), -limits.upper[3 * l + 2], -limits.lower[3 * l + 2]);
  const Mat3 twisted = local * turn(d, phi);
  p->pose[j] = log_rotation(twisted);
  p->world[j] = wp * twisted;
  const Mat3 bent = turn(hinge, bend);
  p->set(l, bent, p->world[j] * bent);
}

// Each limb bone, parent before child, turned so that it points from its joint's keypoint to its
// child's (twist left at zero); the arms then by two-bone IK.
void aim_limbs(const Joints& joints, const FitModel::BlockLimits* limits, BodyPose* p) {
  const std::map<std::string, Vec3>& rest = joints.rest;
  const std::map<std::string, Vec3>& obs = joints.obs;
  for (const auto& limb : kLimbs) {
    if (!joints.seen(limb[0]) || !joints.seen(limb[1])) continue;
    const int j = p->index(limb[0]);
    if (j >= p->nj || p->known[j]) continue;
    const Mat3 wp = p->world_of(p->body.parents[j]);
    const Mat3 local = aim(rest.at(limb[1]) - rest.at(limb[0]), wp.transpose() * (obs.at(limb[1]) - obs.at(limb[0])));
    p->set(j, local, wp * local);
    const std::string upper = limb[0], elbow = limb[1];
    if (limits == nullptr || upper.rfind("upperarm_", 0) != 0) continue;
    bend_arm(joints, *limits, upper, elbow, j, wp, local, p);
  }
}

// The hand's world rotation by Kabsch on its wrist and knuckles (index to pinky); false when
// fewer than 3 knuckles are seen.
bool hand_rotation(const Joints& joints, const std::string& side, Mat3* rh) {
  const std::string wrist = "hand_" + side;
  std::vector<Vec3> hs{joints.rest.at(wrist)}, hd{joints.obs.at(wrist)};
  for (int f = 1; f < 5; ++f) {
    const std::string m = std::string(kFingers[f]) + "_01_" + side;
    if (joints.seen(m)) {
      hs.push_back(joints.rest.at(m));
      hd.push_back(joints.obs.at(m));
    }
  }
  if (hs.size() < 4) return false;
  Vec3 unused;
  kabsch(hs, hd, rh, &unused);
  return true;
}

// Pronation is the forearm's: the hand's turn about the forearm goes to the forearm (within its
// twist range), which keeps the bone where it is, and the wrist keeps flexion and deviation (its
// own twist range is +-20 degrees). Returns the forearm's world rotation, changed or not.
Mat3 pronate_forearm(const FitModel::BlockLimits* limits, bool forearm_seen, int fj, const Mat3& rh,
                     const Mat3& wp, BodyPose* p) {
  if (limits == nullptr || fj <= 0 || fj >= p->nj || !p->known[fj] || !forearm_seen) return wp;
  // About the forearm frame's own twist axis (along the bone; the right arm's points back up it),
  // so that its range clamps the right sign.
  const Mat3 wrist_local = wp.transpose() * rh;
  const Vec3 a0 = limits->axis(static_cast<std::size_t>(fj), 0).normalized();
  const double tau = std::clamp(twist_about(wrist_local, a0), limits->lower[3 * fj], limits->upper[3 * fj]);
  const Mat3 forearm = rotation_from_angle_axis(p->pose[fj]) * turn(a0, tau);
  p->pose[fj] = log_rotation(forearm);
  p->world[fj] = p->world_of(p->body.parents[fj]) * forearm;
  return p->world[fj];
}

// One finger's bones, knuckle to tip, aimed like the limbs from the hand's world rotation `rh`,
// into that hand's pose block of `x`; stops at the first bone whose ends are not both seen.
void aim_finger(const FitModel& model, const Joints& joints, const std::string& finger, const std::string& side,
                const Mat3& rh, Eigen::VectorXd* x) {
  const std::map<std::string, Vec3>& rest = joints.rest;
  const std::map<std::string, Vec3>& obs = joints.obs;
  const std::string hand_block = side == "l" ? "left_hand_pose" : "right_hand_pose";
  const std::vector<std::string> hnames = model.pose_block_joints(hand_block);
  const ParameterBlock& block = model.block(hand_block);
  Mat3 w = rh;
  std::vector<std::string> chain;
  for (int k = 1; k <= 3; ++k) chain.push_back(finger + "_0" + std::to_string(k) + "_" + side);
  chain.push_back(finger + "_tip_" + side);
  for (int k = 0; k < 3; ++k) {
    if (!joints.seen(chain[k]) || !joints.seen(chain[k + 1])) break;
    const Mat3 local = aim(rest.at(chain[k + 1]) - rest.at(chain[k]), w.transpose() * (obs.at(chain[k + 1]) - obs.at(chain[k])));
    const int hjoint = static_cast<int>(std::find(hnames.begin(), hnames.end(), chain[k]) - hnames.begin());
    if (hjoint >= static_cast<int>(hnames.size())) break;
    x->segment<3>(block.offset + 3 * hjoint) = log_rotation(local);
    w = w * local;
  }
}

// One hand ("l" or "r"), when its wrist and 3 knuckles are seen: the wrist's rotation (Kabsch),
// its turn about the forearm given to the forearm, then the fingers.
void place_hand(const FitModel& model, const Joints& joints, const FitModel::BlockLimits* limits,
                const std::string& side, BodyPose* p, Eigen::VectorXd* x) {
  const std::string wrist = "hand_" + side;
  Mat3 rh;
  if (!joints.seen(wrist) || !hand_rotation(joints, side, &rh)) return;
  const int hj = p->index(wrist);
  if (hj >= p->nj) return;
  const int fj = p->body.parents[hj];
  const Mat3 wp = pronate_forearm(limits, joints.seen("lowerarm_" + side), fj, rh, p->world_of(fj), p);
  p->set(hj, wp.transpose() * rh, rh);
  for (const char* f : kFingers) aim_finger(model, joints, f, side, rh, x);
}

// The body pose and translation into their blocks of `x`.
void write_body(const FitModel& model, const BodyPose& p, const Vec3& translation, Eigen::VectorXd* x) {
  const ParameterBlock& bp = model.block("body_pose");
  for (int j = 0; j < p.nj; ++j) x->segment<3>(bp.offset + 3 * j) = p.pose[j];
  x->segment<3>(model.block("translation").offset) = translation;
}

}  // namespace

bool closed_form_start(const FitModel& model, const std::vector<KeypointSet>& sets,
                       Eigen::VectorXd* params) {
  const Joints joints = gather_joints(model, sets);
  BodyPose pose(model);
  Vec3 translation;
  if (!place_torso(joints, &pose, &translation)) return false;
  const FitModel::BlockLimits* limits = body_limits(model, pose.nj);
  aim_limbs(joints, limits, &pose);
  for (const std::string side : {"l", "r"}) place_hand(model, joints, limits, side, &pose, params);
  write_body(model, pose, translation, params);
  return true;
}

}  // namespace tc

#include "solver/closed_form_start.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <map>
#include <string>

#include <Eigen/Geometry>

#include "model/rotation.h"
#include "solver/rigid_fit.h"

namespace tc {
namespace {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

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

// Two-bone inverse kinematics for an arm. Aimed by the shortest arc, the upper arm keeps its rest
// twist and the forearm then has to bend sideways to reach the wrist, which no elbow does (the
// limits allow +-10 degrees), so the fit started in the wrong basin: twisted 90 degrees at the
// forearm, or with the hand turned past its wrist limits (B-frames 1 and 11: 40 and 51 ms).
// Here the upper arm also turns about its own bone until the wrist lies on the elbow's hinge
// circle, and the forearm bends about the hinge alone. `hinge` is the elbow's flexion axis,
// `bend_lo`..`bend_hi` its range (radians, about `hinge`); d the upper arm's and f0 the
// forearm's rest direction; t the wrist's direction from the elbow in the aimed upper arm's
// frame. Returns the upper arm's extra twist and the elbow's bend.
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

}  // namespace

bool closed_form_start(const FrankModel& model, const std::vector<FrankKeypointSet>& sets,
                       Eigen::VectorXd* params) {
  // Rest and observed positions of every named joint / fingertip the frame sees.
  std::map<std::string, Vec3> rest, obs;
  std::map<std::string, int> count;
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(model.num_params());
  for (const FrankKeypointSet& s : sets) {
    const FrankModel::KeypointConvention* conv = model.convention(s.name);
    if (conv == nullptr || conv->joints.empty()) continue;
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
      ++count[name];
    }
  }
  for (auto& kv : obs) kv.second /= count[kv.first];
  std::vector<Vec3> src, dst;
  for (const char* j : {"upperarm_l", "upperarm_r", "thigh_l", "thigh_r"}) {
    if (obs.count(j)) {
      src.push_back(rest[j]);
      dst.push_back(obs[j]);
    }
  }
  if (src.size() < 3) return false;

  const LbsModel& body = model.parts[FrankModel::kBody];
  const std::vector<std::string>& names = model.joint_names[FrankModel::kBody];
  auto index = [&](const std::string& n) {
    return static_cast<int>(std::find(names.begin(), names.end(), n) - names.begin());
  };
  const int nj = body.num_joints();
  std::vector<Vec3> pose(nj, Vec3::Zero());
  std::vector<Mat3> world(nj);
  std::vector<bool> known(nj, false);
  Mat3 r0;
  Vec3 t;
  kabsch(src, dst, &r0, &t);
  pose[0] = log_rotation(r0);
  world[0] = r0;
  known[0] = true;
  const Vec3 root = body.joints.row(0).transpose();
  const Vec3 translation = t + r0 * root - root;
  std::function<Mat3(int)> world_of = [&](int j) -> Mat3 {
    if (!known[j]) {
      world[j] = world_of(body.parents[j]) * rotation_from_angle_axis(pose[j]);
      known[j] = true;
    }
    return world[j];
  };
  static const char* limbs[][2] = {{"upperarm_l", "lowerarm_l"}, {"lowerarm_l", "hand_l"}, {"upperarm_r", "lowerarm_r"},
                                   {"lowerarm_r", "hand_r"},     {"thigh_l", "calf_l"},     {"calf_l", "foot_l"},
                                   {"thigh_r", "calf_r"},         {"calf_r", "foot_r"}};
  // Elbow hinges from the body's joint limits: the forearm's third axis is minus its flexion axis,
  // and its range there, negated, the bend (docs/DESIGN.md, model/joint_limits.py).
  const FrankModel::BlockLimits* limits = model.limits_of("body_pose");
  if (limits != nullptr && static_cast<int>(limits->lower.size()) != 3 * nj) limits = nullptr;
  for (const auto& limb : limbs) {
    if (!obs.count(limb[0]) || !obs.count(limb[1])) continue;
    const int j = index(limb[0]);
    if (j >= nj || known[j]) continue;
    const Mat3 wp = world_of(body.parents[j]);
    const Mat3 local = aim(rest[limb[1]] - rest[limb[0]], wp.transpose() * (obs[limb[1]] - obs[limb[0]]));
    pose[j] = log_rotation(local);
    world[j] = wp * local;
    known[j] = true;
    const std::string upper = limb[0], elbow = limb[1];
    if (limits == nullptr || upper.rfind("upperarm_", 0) != 0) continue;
    const std::string wrist = "hand_" + upper.substr(upper.size() - 1);
    const int l = index(elbow);
    if (l >= nj || !obs.count(wrist)) continue;
    const Vec3 d = (rest[elbow] - rest[upper]).normalized(), f0 = (rest[wrist] - rest[elbow]).normalized();
    const Vec3 hinge = -limits->axis(static_cast<std::size_t>(l), 2).normalized();
    const Vec3 t = world[j].transpose() * (obs[wrist] - obs[elbow]);
    if (t.norm() < 1e-9) continue;
    const auto [phi, bend] = arm_ik(d, f0, hinge, t.normalized(), -limits->upper[3 * l + 2], -limits->lower[3 * l + 2]);
    const Mat3 twisted = local * turn(d, phi);
    pose[j] = log_rotation(twisted);
    world[j] = wp * twisted;
    const Mat3 bent = turn(hinge, bend);
    pose[l] = log_rotation(bent);
    world[l] = world[j] * bent;
    known[l] = true;
  }
  Eigen::VectorXd x = *params;
  static const char* fingers[] = {"thumb", "index", "middle", "ring", "pinky"};
  for (const std::string side : {"l", "r"}) {
    const std::string wrist = "hand_" + side;
    std::vector<Vec3> hs{}, hd{};
    if (!obs.count(wrist)) continue;
    hs.push_back(rest[wrist]);
    hd.push_back(obs[wrist]);
    for (int f = 1; f < 5; ++f) {
      const std::string m = std::string(fingers[f]) + "_01_" + side;
      if (obs.count(m)) {
        hs.push_back(rest[m]);
        hd.push_back(obs[m]);
      }
    }
    if (hs.size() < 4) continue;
    Mat3 rh;
    Vec3 unused;
    kabsch(hs, hd, &rh, &unused);
    const int hj = index(wrist);
    if (hj >= nj) continue;
    Mat3 wp = world_of(body.parents[hj]);
    Mat3 wrist_local = wp.transpose() * rh;
    // Pronation is the forearm's: the hand's turn about the forearm goes to the forearm (within its
    // twist range), which keeps the bone where it is, and the wrist keeps flexion and deviation
    // (its own twist range is +-20 degrees).
    const int fj = body.parents[hj];
    if (limits != nullptr && fj > 0 && fj < nj && known[fj] && obs.count("lowerarm_" + side)) {
      // About the forearm frame's own twist axis (along the bone; the right arm's points back up
      // it), so that its range clamps the right sign.
      const Vec3 a0 = limits->axis(static_cast<std::size_t>(fj), 0).normalized();
      const double tau = std::clamp(twist_about(wrist_local, a0), limits->lower[3 * fj], limits->upper[3 * fj]);
      const Mat3 forearm = rotation_from_angle_axis(pose[fj]) * turn(a0, tau);
      pose[fj] = log_rotation(forearm);
      world[fj] = world_of(body.parents[fj]) * forearm;
      wp = world[fj];
      wrist_local = wp.transpose() * rh;
    }
    pose[hj] = log_rotation(wrist_local);
    world[hj] = rh;
    known[hj] = true;
    const int part = side == "l" ? 2 : 3;
    const std::vector<std::string>& hnames = model.joint_names[part];
    const ParameterBlock& block = model.block(side == "l" ? "left_hand_pose" : "right_hand_pose");
    for (const char* f : fingers) {
      Mat3 w = rh;
      std::vector<std::string> chain;
      for (int k = 1; k <= 3; ++k) chain.push_back(std::string(f) + "_0" + std::to_string(k) + "_" + side);
      chain.push_back(std::string(f) + "_tip_" + side);
      for (int k = 0; k < 3; ++k) {
        if (!obs.count(chain[k]) || !obs.count(chain[k + 1])) break;
        const Mat3 local = aim(rest[chain[k + 1]] - rest[chain[k]], w.transpose() * (obs[chain[k + 1]] - obs[chain[k]]));
        const int hjoint = static_cast<int>(std::find(hnames.begin(), hnames.end(), chain[k]) - hnames.begin());
        if (hjoint <= 0 || hjoint >= static_cast<int>(hnames.size())) break;
        x.segment<3>(block.offset + 3 * (hjoint - 1)) = log_rotation(local);
        w = w * local;
      }
    }
  }
  const ParameterBlock& bp = model.block("body_pose");
  for (int j = 0; j < nj; ++j) x.segment<3>(bp.offset + 3 * j) = pose[j];
  x.segment<3>(model.block("translation").offset) = translation;
  *params = x;
  return true;
}

}  // namespace tc

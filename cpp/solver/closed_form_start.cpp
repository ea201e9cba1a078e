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
  for (const auto& limb : limbs) {
    if (!obs.count(limb[0]) || !obs.count(limb[1])) continue;
    const int j = index(limb[0]);
    if (j >= nj) continue;
    const Mat3 wp = world_of(body.parents[j]);
    const Mat3 local = aim(rest[limb[1]] - rest[limb[0]], wp.transpose() * (obs[limb[1]] - obs[limb[0]]));
    pose[j] = log_rotation(local);
    world[j] = wp * local;
    known[j] = true;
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
    const Mat3 wp = world_of(body.parents[hj]);
    pose[hj] = log_rotation(wp.transpose() * rh);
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

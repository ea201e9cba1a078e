#include "small_frank.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <map>
#include <random>
#include <stdexcept>
#include <tuple>

#include <Eigen/Geometry>

namespace tc_test {
namespace {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Weights = std::vector<std::pair<int, double>>;
using Field = Eigen::Matrix<double, 3, Eigen::Dynamic>;  // a displacement per basis column

constexpr int kBodyIdentity = 4;  // height, girth, arm length, leg length
constexpr int kFaceIdentity = 6;
constexpr int kExpressions = 3;
constexpr int kHandIdentity = 2;  // finger length, finger girth
constexpr int kSeamRings = 3;     // the blend runs from body to part over this many rings

const std::vector<std::string> kBodyNames = {
    "pelvis",     "spine_01", "spine_02",   "spine_03",   "neck_01", "head",   "clavicle_l", "upperarm_l",
    "lowerarm_l", "hand_l",   "clavicle_r", "upperarm_r", "lowerarm_r", "hand_r", "thigh_l", "calf_l",
    "foot_l",     "ball_l",   "thigh_r",    "calf_r",     "foot_r",  "ball_r"};
const std::vector<int> kBodyParents = {-1, 0, 1, 2, 3, 4, 3, 6, 7, 8, 3, 10, 11, 12, 0, 14, 15, 16, 0, 18, 19, 20};
const std::vector<std::string> kFaceNames = {"neck", "head", "jaw", "eye_l", "eye_r"};
const std::vector<int> kFaceParents = {-1, 0, 1, 1, 1};
const std::vector<int> kHandParents = {-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14};
const char* const kFingers[5] = {"thumb", "index", "middle", "ring", "pinky"};

// model/joint_limits.py: (lo_x, hi_x, lo_y, hi_y, lo_z, hi_z) degrees, left side and midline.
const std::map<std::string, std::array<double, 6>> kBodyLimitsDeg = {
    {"pelvis", {-180, 180, -180, 180, -180, 180}}, {"spine_01", {-20, 40, -20, 20, -25, 25}},
    {"spine_02", {-20, 40, -20, 20, -25, 25}},     {"spine_03", {-20, 40, -20, 20, -25, 25}},
    {"neck_01", {-40, 50, -30, 30, -60, 60}},      {"head", {-40, 40, -30, 30, -60, 60}},
    {"clavicle_l", {-15, 15, -20, 15, -20, 20}},   {"upperarm_l", {-90, 90, -135, 50, -120, 60}},
    {"lowerarm_l", {-90, 90, -10, 10, -150, 5}},   {"hand_l", {-20, 20, -70, 70, -30, 30}},
    {"thigh_l", {-120, 30, -50, 30, -45, 45}},     {"calf_l", {-5, 150, -10, 10, -10, 10}},
    {"foot_l", {-30, 50, -25, 25, -25, 25}},       {"ball_l", {-40, 30, -5, 5, -5, 5}}};
const std::array<std::array<double, 6>, 3> kFingerLimitsDeg = {
    {{-20, 90, -20, 20, -10, 10}, {-5, 110, -5, 5, -5, 5}, {-5, 80, -5, 5, -5, 5}}};
const std::array<std::array<double, 6>, 3> kThumbLimitsDeg = {
    {{-30, 50, -40, 40, -30, 30}, {-10, 60, -10, 10, -10, 10}, {-10, 80, -5, 5, -5, 5}}};
const std::map<std::string, std::array<double, 6>> kFaceLimitsDeg = {
    {"jaw", {-2, 25, -8, 8, -8, 8}}, {"eye_l", {-25, 25, -5, 5, -35, 35}}, {"eye_r", {-25, 25, -5, 5, -35, 35}}};

const Mat3 kMirror = Vec3(-1.0, 1.0, 1.0).asDiagonal();

int index_of(const std::vector<std::string>& names, const std::string& name) {
  const auto it = std::find(names.begin(), names.end(), name);
  if (it == names.end()) throw std::logic_error("small_frank: no joint " + name);
  return static_cast<int>(it - names.begin());
}

// ------------------------------------------------------------------ skeletons (body rest frame)

std::vector<Vec3> body_rest_joints() {
  const std::map<std::string, Vec3> left = {
      {"pelvis", {0, 0, 1.00}},          {"spine_01", {0, 0.01, 1.10}},      {"spine_02", {0, 0.01, 1.22}},
      {"spine_03", {0, 0, 1.35}},        {"neck_01", {0, 0.01, 1.50}},       {"head", {0, 0, 1.60}},
      {"clavicle_l", {0.03, -0.02, 1.45}}, {"upperarm_l", {0.18, 0, 1.45}}, {"lowerarm_l", {0.35, -0.03, 1.22}},
      {"hand_l", {0.48, -0.16, 1.06}},   {"thigh_l", {0.09, 0, 0.95}},      {"calf_l", {0.10, -0.01, 0.52}},
      {"foot_l", {0.10, 0.02, 0.10}},    {"ball_l", {0.10, -0.12, 0.02}}};
  std::vector<Vec3> out;
  for (const std::string& n : kBodyNames) {
    const bool right = n.size() > 2 && n.compare(n.size() - 2, 2, "_r") == 0;
    out.push_back(right ? Vec3(kMirror * left.at(n.substr(0, n.size() - 2) + "_l")) : left.at(n));
  }
  return out;
}

std::vector<Vec3> face_rest_joints(const std::vector<Vec3>& body) {
  const Vec3 neck = body[index_of(kBodyNames, "neck_01")] + Vec3(0, 0, 0.01);  // delta: the root sits off a
  return {neck, body[index_of(kBodyNames, "head")], {0, -0.05, 1.61}, {0.03, -0.08, 1.70}, {-0.03, -0.08, 1.70}};
}

struct HandSkeleton {
  std::vector<std::string> names;
  std::vector<Vec3> joints;               // body rest frame
  std::array<Vec3, 5> tips;               // fingertips (not joints)
};

HandSkeleton hand_skeleton(const std::vector<Vec3>& body, char side) {
  const std::string s(1, side);
  // Built for the left hand; the right one is its mirror image.
  const Vec3 wrist = body[index_of(kBodyNames, "hand_l")];
  const Vec3 d = (wrist - body[index_of(kBodyNames, "lowerarm_l")]).normalized();  // along the hand
  const Vec3 across = d.cross(Vec3::UnitZ()).normalized();                             // knuckle line
  const Vec3 thumb_dir = (0.7 * d + 0.7 * across).normalized();
  HandSkeleton h;
  std::vector<Vec3> joints = {wrist};
  std::array<Vec3, 5> tips;
  const double offsets[5] = {0.0, 0.03, 0.01, -0.01, -0.03};
  for (int f = 0; f < 5; ++f) {
    const Vec3 dir = f == 0 ? thumb_dir : d;
    Vec3 p = f == 0 ? Vec3(wrist + 0.02 * d + 0.02 * across) : Vec3(wrist + 0.095 * d + offsets[f] * across);
    const double lengths[4] = {f == 0 ? 0.035 : 0.045, f == 0 ? 0.032 : 0.028, f == 0 ? 0.028 : 0.022, 0.0};
    for (int k = 0; k < 3; ++k) {
      joints.push_back(p);
      p += lengths[k] * dir;
    }
    tips[f] = p;
  }
  h.names.push_back("hand_" + s);
  for (const char* f : kFingers) {
    for (int k = 1; k <= 3; ++k) h.names.push_back(std::string(f) + "_0" + std::to_string(k) + "_" + s);
  }
  const Mat3 m = side == 'l' ? Mat3::Identity() : kMirror;
  for (const Vec3& j : joints) h.joints.push_back(m * j);
  for (int f = 0; f < 5; ++f) h.tips[f] = m * tips[f];
  return h;
}

// ------------------------------------------------------------------ mesh

struct Vertex {
  Vec3 pos;                     // body rest frame
  Weights body_skin;            // over body joints
  Weights part_skin;            // over the covering part's joints
  double alpha = 0.0;           // unified blend towards the part
  bool seam = false;
  Field body_identity = Field::Zero(3, kBodyIdentity);
  Field part_identity;          // the part's identity columns
  Field expression;             // the face's expression columns
};

struct Region {
  std::vector<Vertex> vertices;
  std::vector<Eigen::Vector3i> faces;
  std::map<std::string, std::vector<int>> rings;  // named rings, local vertex ids
};

struct Ring {
  std::vector<Vec3> points, radial;
};

// n points on a circle about `axis`, counter-clockwise seen from its tip.
Ring ring(const Vec3& centre, const Vec3& axis, double radius, int n) {
  const Vec3 d = axis.normalized();
  const Vec3 e = std::abs(d.x()) < 0.8 ? Vec3::UnitX() : Vec3::UnitY();
  const Vec3 u = d.cross(e).normalized(), v = d.cross(u);
  Ring r;
  for (int i = 0; i < n; ++i) {
    const double a = 2.0 * M_PI * i / n;
    const Vec3 radial = std::cos(a) * u + std::sin(a) * v;
    r.points.push_back(centre + radius * radial);
    r.radial.push_back(radius * radial);
  }
  return r;
}

/// A tube along start -> end: rings at fractions ts, quads between consecutive rings (outward
/// normals). `make` fills a vertex from its ring's fraction t, position and radial offset.
void add_tube(Region* region, const Vec3& start, const Vec3& end, double radius, int n, const std::vector<double>& ts,
              const std::function<Vertex(double t, const Vec3& pos, const Vec3& radial)>& make,
              const std::map<double, std::string>& ring_names = {}) {
  const int first = static_cast<int>(region->vertices.size());
  for (double t : ts) {
    const Ring r = ring(start + t * (end - start), end - start, radius, n);
    if (ring_names.count(t)) {
      std::vector<int>& named = region->rings[ring_names.at(t)];
      for (int i = 0; i < n; ++i) named.push_back(static_cast<int>(region->vertices.size()) + i);
    }
    for (int i = 0; i < n; ++i) region->vertices.push_back(make(t, r.points[i], r.radial[i]));
  }
  for (std::size_t k = 0; k + 1 < ts.size(); ++k) {
    const int a = first + static_cast<int>(k) * n, b = a + n;
    for (int i = 0; i < n; ++i) {
      const int i1 = (i + 1) % n;
      region->faces.emplace_back(a + i, a + i1, b + i1);
      region->faces.emplace_back(a + i, b + i1, b + i);
    }
  }
}

/// Skin weights at a ring: the joint ring (t = 0) blends with the parent, the rest is the owner's.
Weights ring_skin(int owner, int parent, double t) {
  if (t == 0.0 && parent >= 0) return {{owner, 0.6}, {parent, 0.4}};
  return {{owner, 1.0}};
}

/// Body identity fields: a displacement of every joint per column, and a girth per column.
struct BodyFields {
  std::vector<Field> joint;  // per body joint, 3 x K
  Eigen::VectorXd girth;     // per column: radial offsets scale by this
};

BodyFields body_fields(const std::vector<Vec3>& j) {
  BodyFields f;
  f.joint.assign(j.size(), Field::Zero(3, kBodyIdentity));
  f.girth = Eigen::VectorXd::Zero(kBodyIdentity);
  const Vec3 pelvis = j[0];
  for (std::size_t i = 0; i < j.size(); ++i) f.joint[i].col(0) = 0.05 * (j[i] - pelvis);  // height
  f.girth[0] = 0.05;
  f.girth[1] = 0.25;                                                                         // girth only
  for (const char* s : {"l", "r"}) {
    const std::string side(s);
    const Vec3 shoulder = j[index_of(kBodyNames, "upperarm_" + side)];
    for (const char* n : {"lowerarm_", "hand_"}) {
      const int i = index_of(kBodyNames, n + side);
      f.joint[i].col(2) = 0.06 * (j[i] - shoulder);  // arm length
    }
    const Vec3 hip = j[index_of(kBodyNames, "thigh_" + side)];
    for (const char* n : {"calf_", "foot_", "ball_"}) {
      const int i = index_of(kBodyNames, n + side);
      f.joint[i].col(3) = 0.06 * (j[i] - hip);  // leg length
    }
  }
  return f;
}

/// A smooth made-up displacement field (deterministic).
Vec3 wobble(const Vec3& p, int column, double amplitude) {
  const Vec3 w(3.0 + column, 5.0 - column, 4.0 + 0.5 * column);
  return amplitude * Vec3(std::sin(w.dot(p) * 10.0 + column), std::cos(w.dot(p) * 7.0 + 2 * column),
                          std::sin(w.dot(p) * 9.0 - column));
}

// ------------------------------------------------------------------ regions

/// The body's own tubes (not covered by a part).
Region body_region(const std::vector<Vec3>& j, const BodyFields& f) {
  Region r;
  const std::vector<double> ts = {0.0, 1.0 / 3.0, 2.0 / 3.0};
  auto segment = [&](const std::string& owner_name, const std::string& end_name, const Vec3* leaf_end, double radius,
                     const std::map<double, std::string>& names) {
    const int owner = index_of(kBodyNames, owner_name);
    const int end = end_name.empty() ? -1 : index_of(kBodyNames, end_name);
    const Vec3 e = end >= 0 ? j[end] : *leaf_end;
    add_tube(&r, j[owner], e, radius, 8, ts, [&](double t, const Vec3& pos, const Vec3& radial) {
      Vertex v;
      v.pos = pos;
      v.body_skin = ring_skin(owner, kBodyParents[owner], t);
      const Field& de = end >= 0 ? f.joint[end] : f.joint[owner];
      v.body_identity = (1.0 - t) * f.joint[owner] + t * de + radial * f.girth.transpose();
      return v;
    }, names);
  };
  segment("pelvis", "spine_01", nullptr, 0.14, {{0.0, "pelvis"}});
  segment("pelvis", "thigh_l", nullptr, 0.09, {});
  segment("pelvis", "thigh_r", nullptr, 0.09, {});
  segment("spine_01", "spine_02", nullptr, 0.14, {});
  segment("spine_02", "spine_03", nullptr, 0.15, {});
  segment("spine_03", "neck_01", nullptr, 0.14, {});
  segment("neck_01", "head", nullptr, 0.06, {{0.0, "neck_01"}});
  for (const char* s : {"l", "r"}) {
    const std::string side(s);
    segment("clavicle_" + side, "upperarm_" + side, nullptr, 0.05, {});
    segment("upperarm_" + side, "lowerarm_" + side, nullptr, 0.05, {{0.0, "upperarm_" + side}});
    segment("lowerarm_" + side, "hand_" + side, nullptr, 0.04, {{0.0, "lowerarm_" + side}});
    segment("thigh_" + side, "calf_" + side, nullptr, 0.08, {{0.0, "thigh_" + side}});
    segment("calf_" + side, "foot_" + side, nullptr, 0.06, {{0.0, "calf_" + side}});
    segment("foot_" + side, "ball_" + side, nullptr, 0.04, {{0.0, "foot_" + side}});
    const Vec3 toe = j[index_of(kBodyNames, "ball_" + side)] + Vec3(0, -0.08, 0);
    segment("ball_" + side, "", &toe, 0.03, {});
  }
  return r;
}

/// The head, covered by the face: a skull tube (its joint ring at the head is the seam) and a
/// chin on the jaw. Face part joints: neck 0, head 1, jaw 2. The body's covered vertices move
/// with the attachment joint's identity shift, as the part riding on it does.
Region face_cover_region(const std::vector<Vec3>& body, const std::vector<Vec3>& face, const BodyFields& f) {
  Region r;
  const int head = index_of(kBodyNames, "head"), neck = index_of(kBodyNames, "neck_01");
  const Vec3 top = body[head] + Vec3(0, 0, 0.20);
  add_tube(&r, body[head], top, 0.09, 8, {0.0, 1.0 / 3.0, 2.0 / 3.0}, [&](double t, const Vec3& pos, const Vec3&) {
    Vertex v;
    v.pos = pos;
    v.body_skin = ring_skin(head, neck, t);
    v.part_skin = t == 0.0 ? Weights{{1, 0.6}, {0, 0.4}} : Weights{{1, 1.0}};
    v.seam = t == 0.0;
    v.alpha = 3.0 * t / kSeamRings;  // ring k of the three is k rings from the seam
    v.body_identity = f.joint[neck];
    v.part_identity = Field::Zero(3, kFaceIdentity);
    v.expression = Field::Zero(3, kExpressions);
    if (!v.seam) {
      for (int k = 0; k < kFaceIdentity; ++k) v.part_identity.col(k) = wobble(pos, k, 0.004);
      if (pos.y() < body[head].y()) v.expression.col(1) = 0.01 * (pos - body[head]).normalized();  // cheeks out
      v.expression.col(2) = wobble(pos, 7, 0.003);
    }
    return v;
  }, {{2.0 / 3.0, "nose"}});
  const Vec3 chin = face[2] + Vec3(0, -0.05, -0.04);
  add_tube(&r, face[2], chin, 0.025, 6, {0.0, 0.5, 1.0}, [&](double t, const Vec3& pos, const Vec3&) {
    Vertex v;
    v.pos = pos;
    v.body_skin = {{head, 1.0}};
    v.part_skin = {{2, 1.0}};
    v.alpha = 1.0;
    v.body_identity = f.joint[neck];
    v.part_identity = Field::Zero(3, kFaceIdentity);
    for (int k = 0; k < kFaceIdentity; ++k) v.part_identity.col(k) = wobble(pos, k + 3, 0.004);
    v.expression = Field::Zero(3, kExpressions);
    v.expression.col(0) = (0.3 + t) * Vec3(0, 0.01, -0.015);  // mouth open
    v.expression.col(2) = wobble(pos, 8, 0.003);
    return v;
  });
  return r;
}

/// The eyeballs: face vertices that cover no body vertex (new unified vertices).
Region face_helper_region(const std::vector<Vec3>& face) {
  Region r;
  for (int e = 3; e <= 4; ++e) {
    add_tube(&r, face[e] + Vec3(0, 0.004, 0), face[e] + Vec3(0, -0.004, 0), 0.012, 4, {0.0, 1.0},
             [&](double, const Vec3& pos, const Vec3&) {
               Vertex v;
               v.pos = pos;
               v.part_skin = {{e, 1.0}};
               v.alpha = 1.0;
               v.part_identity = Field::Zero(3, kFaceIdentity);
               for (int k = 0; k < kFaceIdentity; ++k) v.part_identity.col(k) = wobble(pos, k, 0.002);
               v.expression = Field::Zero(3, kExpressions);
               return v;
             });
  }
  return r;
}

/// A hand, covered by its hand part: the palm (its wrist ring is the seam) and five fingers.
Region hand_cover_region(const HandSkeleton& h, const BodyFields& f, char side) {
  Region r;
  const std::string s(1, side);
  const int wrist = index_of(kBodyNames, "hand_" + s), elbow = index_of(kBodyNames, "lowerarm_" + s);
  const Vec3 w = h.joints[0];
  const Vec3 palm_end = h.joints[index_of(h.names, "middle_01_" + s)];
  add_tube(&r, w, palm_end, 0.03, 8, {0.0, 1.0 / 3.0, 2.0 / 3.0}, [&](double t, const Vec3& pos, const Vec3&) {
    Vertex v;
    v.pos = pos;
    // The wrist ring and the next blend with the forearm: their part vertices ride on both.
    v.body_skin = t == 0.0 ? ring_skin(wrist, elbow, t) : t < 0.5 ? Weights{{wrist, 0.8}, {elbow, 0.2}} : Weights{{wrist, 1.0}};
    v.part_skin = {{0, 1.0}};
    v.seam = t == 0.0;
    v.alpha = 3.0 * t / kSeamRings;
    v.body_identity = f.joint[wrist];
    v.part_identity = Field::Zero(3, kHandIdentity);
    if (!v.seam) v.part_identity.col(0) = 0.06 * (pos - w);
    return v;
  }, {{0.0, "hand_" + s}});
  for (int fi = 0; fi < 5; ++fi) {
    for (int k = 0; k < 3; ++k) {
      const int j = 1 + 3 * fi + k;
      const Vec3 end = k < 2 ? h.joints[j + 1] : h.tips[fi];
      const std::vector<double> ts = k < 2 ? std::vector<double>{0.0, 0.5} : std::vector<double>{0.0, 0.5, 1.0};
      std::map<double, std::string> names = {{0.0, h.names[j]}};
      if (k == 2) names[1.0] = std::string(kFingers[fi]) + "_tip_" + s;
      add_tube(&r, h.joints[j], end, 0.008, 6, ts, [&](double t, const Vec3& pos, const Vec3& radial) {
        Vertex v;
        v.pos = pos;
        v.body_skin = {{wrist, 1.0}};  // the body has no finger joints
        v.part_skin = ring_skin(j, kHandParents[j], t);
        v.alpha = 1.0;
        v.body_identity = f.joint[wrist];
        v.part_identity = Field::Zero(3, kHandIdentity);
        v.part_identity.col(0) = 0.06 * (pos - w);
        v.part_identity.col(1) = 0.3 * radial;
        return v;
      }, names);
    }
  }
  return r;
}

// ------------------------------------------------------------------ parts

/// Part rest frame -> body rest frame.
struct Placement {
  Mat3 rotation = Mat3::Identity();
  Vec3 translation = Vec3::Zero();
  Vec3 to_part(const Vec3& p) const { return rotation.transpose() * (p - translation); }
};

/// The face shares the body's head rotation, an angle-axis in the body's axes: its frame may only
/// shift (the real model's turns by 0.015 degrees).
Placement face_placement() { return {Mat3::Identity(), Vec3(0.05, -0.02, 0.10)}; }

Placement hand_placement(char side, double turn_deg) {
  const Placement left{Eigen::AngleAxisd(turn_deg * M_PI / 180.0, Vec3(1.0, -0.4, 0.2).normalized()).toRotationMatrix(),
                       Vec3(-0.30, 0.10, -0.90)};
  if (side == 'l') return left;
  return {kMirror * left.rotation * kMirror, kMirror * left.translation};  // the right hand: the left one mirrored
}

void fill_skin(const std::vector<Weights>& skin, tc::LbsModel* m) {
  std::vector<int> indptr{0}, joints;
  std::vector<double> weights;
  for (const Weights& w : skin) {
    for (const auto& [j, x] : w) {
      joints.push_back(j);
      weights.push_back(x);
    }
    indptr.push_back(static_cast<int>(joints.size()));
  }
  m->skin_indptr = Eigen::Map<const Eigen::VectorXi>(indptr.data(), static_cast<Eigen::Index>(indptr.size()));
  m->skin_joints = Eigen::Map<const Eigen::VectorXi>(joints.data(), static_cast<Eigen::Index>(joints.size()));
  m->skin_weights = Eigen::Map<const Eigen::VectorXd>(weights.data(), static_cast<Eigen::Index>(weights.size()));
}

/// One part's LbsModel in its own rest frame from its vertices (body frame) and joints.
tc::LbsModel part_model(const std::vector<const Vertex*>& vs, const std::vector<Eigen::Vector3i>& faces,
                        const std::vector<Vec3>& joints, const std::vector<int>& parents, const Placement& place,
                        bool body, const std::vector<Field>& joint_identity, int num_identity, int num_expressions) {
  tc::LbsModel m;
  const int n = static_cast<int>(vs.size()), nj = static_cast<int>(joints.size());
  m.vertices.resize(n, 3);
  m.identity_basis = tc::RowMatrixXd::Zero(3 * n, num_identity);
  m.expression_basis = tc::RowMatrixXd::Zero(3 * n, num_expressions);
  std::vector<Weights> skin;
  for (int i = 0; i < n; ++i) {
    const Vertex& v = *vs[i];
    m.vertices.row(i) = place.to_part(v.pos).transpose();
    const Field id = place.rotation.transpose() * (body ? v.body_identity : v.part_identity);
    m.identity_basis.middleRows(3 * i, 3) = id;
    if (num_expressions > 0) m.expression_basis.middleRows(3 * i, 3) = place.rotation.transpose() * v.expression;
    skin.push_back(body ? v.body_skin : v.part_skin);
  }
  fill_skin(skin, &m);
  m.faces.resize(static_cast<Eigen::Index>(faces.size()), 3);
  for (std::size_t f = 0; f < faces.size(); ++f) m.faces.row(static_cast<Eigen::Index>(f)) = faces[f].transpose();
  m.parents = Eigen::Map<const Eigen::VectorXi>(parents.data(), nj);
  m.joints.resize(nj, 3);
  m.identity_joint_basis = tc::RowMatrixXd::Zero(3 * nj, num_identity);
  for (int j = 0; j < nj; ++j) {
    m.joints.row(j) = place.to_part(joints[j]).transpose();
    if (!joint_identity.empty()) m.identity_joint_basis.middleRows(3 * j, 3) = place.rotation.transpose() * joint_identity[j];
  }
  return m;
}

/// How a part vertex rides on the body (frank_builder.attachment_skin): its covered body
/// vertex's weights, those on a or below folded into a, those off a's chain dropped.
void ride_like_body(const std::vector<const Vertex*>& vs, int a, tc::PartAttachment* att) {
  std::vector<bool> on_chain(kBodyParents.size(), false), below(kBodyParents.size(), false);
  for (int j = a; j >= 0; j = kBodyParents[j]) on_chain[j] = true;
  for (std::size_t j = 0; j < kBodyParents.size(); ++j) {
    for (int k = static_cast<int>(j); k >= 0; k = kBodyParents[k]) below[j] = below[j] || k == a;
  }
  att->skin_indptr = {0};
  for (const Vertex* v : vs) {
    std::map<int, double> row;
    if (v->body_skin.empty()) row[a] = 1.0;  // covers no body vertex: rigid on a
    for (const auto& [j, w] : v->body_skin) {
      if (below[j]) row[a] += w;
      else if (on_chain[j]) row[j] += w;
    }
    double total = 0.0;
    for (const auto& kv : row) total += kv.second;
    for (const auto& [j, w] : row) {
      att->skin_joints.push_back(j);
      att->skin_weights.push_back(w / total);
    }
    att->skin_indptr.push_back(static_cast<std::int32_t>(att->skin_joints.size()));
  }
}

// ------------------------------------------------------------------ joint limits

std::array<Vec3, 2> box(const std::array<double, 6>& deg) {
  const double r = M_PI / 180.0;
  return {Vec3(deg[0], deg[2], deg[4]) * r, Vec3(deg[1], deg[3], deg[5]) * r};
}

Mat3 mirror_frame(const Mat3& frame) { return -kMirror * frame; }

struct Limits {
  std::vector<Mat3> frames;
  std::vector<Vec3> lower, upper;
};

Vec3 palm_normal(const std::vector<Vec3>& left_hand) {  // joints in kHandParents order, a left hand
  const Vec3 back = (left_hand[4] - left_hand[0]).cross(left_hand[13] - left_hand[0]);  // index_01, pinky_01
  return -back.normalized();
}

Limits body_limits(const std::vector<Vec3>& joints, const std::vector<Vec3>& left_hand_body_frame) {
  Limits l;
  for (const std::string& n : kBodyNames) {
    const bool right = n.size() > 2 && n.compare(n.size() - 2, 2, "_r") == 0;
    const auto b = box(kBodyLimitsDeg.at(right ? n.substr(0, n.size() - 2) + "_l" : n));
    l.frames.push_back(right ? mirror_frame(Mat3::Identity()) : Mat3::Identity());
    l.lower.push_back(b[0]);
    l.upper.push_back(b[1]);
  }
  for (const char* s : {"l", "r"}) {
    const std::string side(s);
    const int iu = index_of(kBodyNames, "upperarm_" + side), il = index_of(kBodyNames, "lowerarm_" + side),
              ih = index_of(kBodyNames, "hand_" + side);
    const Mat3 m = side == "l" ? Mat3::Identity() : kMirror;
    const Vec3 upper = (m * (joints[il] - joints[iu])).normalized(), fore = (m * (joints[ih] - joints[il])).normalized();
    const Vec3 y = (Vec3::UnitY() - upper.y() * upper).normalized();
    const Vec3 hinge = upper.cross(fore);
    const double bend = std::atan2(hinge.norm(), upper.dot(fore));
    const Vec3 z = -hinge.normalized();
    Mat3 fu, ff;
    fu << upper, y, upper.cross(y);
    ff << fore, z.cross(fore), z;
    l.frames[iu] = side == "l" ? fu : mirror_frame(fu);
    l.frames[il] = side == "l" ? ff : mirror_frame(ff);
    l.lower[il].z() += bend;
    l.upper[il].z() += bend;
  }
  const Vec3 d = (left_hand_body_frame[7] - left_hand_body_frame[0]).normalized();  // wrist -> middle_01
  const Vec3 flex = d.cross(palm_normal(left_hand_body_frame)).normalized();
  Mat3 wf;
  wf << d, flex, d.cross(flex);
  l.frames[index_of(kBodyNames, "hand_l")] = wf;
  l.frames[index_of(kBodyNames, "hand_r")] = mirror_frame(wf);
  return l;
}

/// The 15 finger joints' limits (the wrist root has no block), in the hand part's frame.
Limits hand_limits(const std::vector<Vec3>& part_joints, char side) {
  std::vector<Vec3> left = part_joints;
  if (side == 'r') {
    for (Vec3& p : left) p = kMirror * p;
  }
  const Vec3 palm = palm_normal(left);
  Limits l;
  for (int i = 1; i < static_cast<int>(left.size()); ++i) {
    int child = -1;
    for (int c = 0; c < static_cast<int>(kHandParents.size()) && child < 0; ++c) {
      if (kHandParents[c] == i) child = c;
    }
    const Vec3 d = (child >= 0 ? Vec3(left[child] - left[i]) : Vec3(left[i] - left[kHandParents[i]])).normalized();
    const Vec3 flex = d.cross(palm).normalized();
    Mat3 f;
    f << flex, d.cross(flex), d;
    l.frames.push_back(side == 'r' ? mirror_frame(f) : f);
    const int finger = (i - 1) / 3, k = (i - 1) % 3;
    const auto b = box(finger == 0 ? kThumbLimitsDeg[k] : kFingerLimitsDeg[k]);
    l.lower.push_back(b[0]);
    l.upper.push_back(b[1]);
  }
  return l;
}

tc::FrankModel::BlockLimits block_limits(const std::string& block, const Limits& l) {
  tc::FrankModel::BlockLimits out;
  out.block = block;
  for (std::size_t j = 0; j < l.frames.size(); ++j) {
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) out.frames.push_back(l.frames[j](r, c));
    }
    for (int a = 0; a < 3; ++a) {
      out.lower.push_back(l.lower[j][a]);
      out.upper.push_back(l.upper[j][a]);
    }
  }
  return out;
}

// ------------------------------------------------------------------ layout and keypoints

void add_block(tc::FrankModel* m, const std::string& name, int size,
               const std::vector<std::tuple<int, int, tc::PartTarget, int, int>>& maps) {
  const int offset = m->parameter_blocks.empty() ? 0 : m->parameter_blocks.back().offset + m->parameter_blocks.back().size;
  m->parameter_blocks.push_back({name, offset, size});
  for (const auto& [block_offset, part, target, part_offset, count] : maps) {
    m->maps.push_back({offset + block_offset, part, target, part_offset, count});
  }
}

void layout(tc::FrankModel* m) {
  using T = tc::PartTarget;
  const int nb = static_cast<int>(kBodyNames.size());
  add_block(m, "translation", 3, {{0, 0, T::kTranslation, 0, 3}});
  // The face's head turns with the body's head.
  add_block(m, "body_pose", 3 * nb, {{0, 0, T::kPose, 0, 3 * nb}, {3 * index_of(kBodyNames, "head"), 1, T::kPose, 3, 3}});
  add_block(m, "body_identity", kBodyIdentity, {{0, 0, T::kIdentity, 0, kBodyIdentity}});
  add_block(m, "face_pose", 9, {{0, 1, T::kPose, 6, 9}});  // jaw, eye_l, eye_r
  add_block(m, "face_identity", kFaceIdentity, {{0, 1, T::kIdentity, 0, kFaceIdentity}});
  add_block(m, "expression", kExpressions, {{0, 1, T::kExpression, 0, kExpressions}});
  add_block(m, "left_hand_pose", 45, {{0, 2, T::kPose, 3, 45}});
  add_block(m, "right_hand_pose", 45, {{0, 3, T::kPose, 3, 45}});
  add_block(m, "hand_identity", kHandIdentity,
            {{0, 2, T::kIdentity, 0, kHandIdentity}, {0, 3, T::kIdentity, 0, kHandIdentity}});
}

/// A regressor row: the centroid of the given unified vertices.
void add_centroid(tc::FrankModel::KeypointConvention* c, const std::vector<int>& ids, const std::string& joint) {
  for (int id : ids) {
    c->ids.push_back(id);
    c->weights.push_back(1.0 / static_cast<double>(ids.size()));
  }
  c->indptr.push_back(static_cast<std::int32_t>(c->ids.size()));
  c->joints.push_back(joint);
}

tc::FrankModel::KeypointConvention convention(const std::string& name, const std::string& group, double lo, double hi) {
  tc::FrankModel::KeypointConvention c;
  c.name = name;
  c.group = group;
  c.indptr = {0};
  c.extent_lo = lo;
  c.extent_hi = hi;
  return c;
}

/// Everything cut in the body's rest frame: skeletons, the body's own tubes, the regions the
/// parts cover (face, left hand, right hand) and the eyes.
struct Pieces {
  std::vector<Vec3> body_joints, face_joints;
  std::array<HandSkeleton, 2> hands;
  BodyFields fields;
  Region body_only, eyes;
  std::array<Region, 3> covers;
  std::array<int, 4> cover_start{};  // body vertex id of each part's first covered vertex
  std::vector<const Vertex*> body_vertices;
  std::vector<Eigen::Vector3i> body_faces;
  int num_body() const { return static_cast<int>(body_vertices.size()); }
};

/// Appends a region's vertices and faces; returns the index of its first vertex.
int append(const Region& r, std::vector<const Vertex*>* vs, std::vector<Eigen::Vector3i>* faces) {
  const int base = static_cast<int>(vs->size());
  for (const Vertex& v : r.vertices) vs->push_back(&v);
  for (const Eigen::Vector3i& f : r.faces) faces->push_back(f + Eigen::Vector3i::Constant(base));
  return base;
}

void cut(Pieces* p) {
  p->body_joints = body_rest_joints();
  p->face_joints = face_rest_joints(p->body_joints);
  p->hands = {hand_skeleton(p->body_joints, 'l'), hand_skeleton(p->body_joints, 'r')};
  p->fields = body_fields(p->body_joints);
  p->body_only = body_region(p->body_joints, p->fields);
  p->covers = {face_cover_region(p->body_joints, p->face_joints, p->fields),
               hand_cover_region(p->hands[0], p->fields, 'l'), hand_cover_region(p->hands[1], p->fields, 'r')};
  p->eyes = face_helper_region(p->face_joints);
  // Body vertices: its own, then the ones each part covers (unified ids = body ids).
  append(p->body_only, &p->body_vertices, &p->body_faces);
  for (int c = 0; c < 3; ++c) p->cover_start[c + 1] = append(p->covers[c], &p->body_vertices, &p->body_faces);
}

/// The four parts, each in its own rest frame, their attachments and seams.
void add_parts(const Pieces& pc, double hand_frame_turn_deg, tc::FrankModel* m) {
  m->joint_names = {kBodyNames, kFaceNames, pc.hands[0].names, pc.hands[1].names};
  m->parts[0] = part_model(pc.body_vertices, pc.body_faces, pc.body_joints, kBodyParents, Placement{}, true,
                           pc.fields.joint, kBodyIdentity, 0);
  const Placement place[4] = {Placement{}, face_placement(), hand_placement('l', hand_frame_turn_deg),
                              hand_placement('r', hand_frame_turn_deg)};
  const std::vector<Vec3>* part_joints[4] = {nullptr, &pc.face_joints, &pc.hands[0].joints, &pc.hands[1].joints};
  const std::string attach_joint[4] = {"", "neck_01", "hand_l", "hand_r"};
  for (int p = 1; p < 4; ++p) {
    // Its covered vertices (the face also its eyes).
    std::vector<const Vertex*> vs;
    std::vector<Eigen::Vector3i> faces;
    append(pc.covers[p - 1], &vs, &faces);
    if (p == 1) append(pc.eyes, &vs, &faces);
    const std::vector<Vec3>& joints = *part_joints[p];
    const int k = p == 1 ? kFaceIdentity : kHandIdentity;
    std::vector<Field> joint_identity(joints.size(), Field::Zero(3, k));
    for (std::size_t j = 1; j < joints.size(); ++j) {
      // The face's jaw and eyes shift a little (neck and head stay); the fingers lengthen.
      if (p == 1 && j >= 2) joint_identity[j].col(0) = Vec3(0, -0.002, 0.001);
      if (p > 1) joint_identity[j].col(0) = 0.06 * (joints[j] - joints[0]);
    }
    m->parts[p] = part_model(vs, faces, joints, p == 1 ? kFaceParents : kHandParents, place[p], false, joint_identity, k,
                             p == 1 ? kExpressions : 0);
    tc::PartAttachment& att = m->attachments[p];
    att.body_joint = index_of(kBodyNames, attach_joint[p]);
    att.gamma_rotation = place[p].rotation;
    att.offset = joints[0] - pc.body_joints[att.body_joint];
    ride_like_body(vs, att.body_joint, &att);
    const std::vector<Vertex>& covered = pc.covers[p - 1].vertices;
    for (std::size_t i = 0; i < covered.size(); ++i) {
      if (covered[i].seam) m->seams.push_back({p, pc.cover_start[p] + static_cast<int>(i), static_cast<int>(i)});
    }
  }
}

/// C: body vertices from the body, covered ones blend towards their part; then the eyes. The
/// unified triangles: the body's and the eyes'.
void add_blending(const Pieces& pc, tc::FrankModel* m) {
  const int nb = pc.num_body();
  std::array<int, 5> source_offset{0, nb, 0, 0, 0};
  for (int p = 1; p < 4; ++p) source_offset[p + 1] = source_offset[p] + m->parts[p].num_vertices();
  m->blend_indptr = {0};
  auto blend_row = [&](const std::vector<std::pair<int, double>>& row) {
    for (const auto& [s, w] : row) {
      if (w <= 0.0) continue;
      m->blend_sources.push_back(s);
      m->blend_weights.push_back(w);
    }
    m->blend_indptr.push_back(static_cast<std::int32_t>(m->blend_sources.size()));
  };
  for (int u = 0; u < pc.cover_start[1]; ++u) blend_row({{u, 1.0}});
  for (int p = 1; p < 4; ++p) {
    for (std::size_t i = 0; i < pc.covers[p - 1].vertices.size(); ++i) {
      const double a = pc.covers[p - 1].vertices[i].alpha;
      blend_row({{pc.cover_start[p] + static_cast<int>(i), 1.0 - a}, {source_offset[p] + static_cast<int>(i), a}});
    }
  }
  const int eye_source = source_offset[1] + static_cast<int>(pc.covers[0].vertices.size());
  for (std::size_t i = 0; i < pc.eyes.vertices.size(); ++i) blend_row({{eye_source + static_cast<int>(i), 1.0}});
  const std::size_t nf = pc.body_faces.size();
  m->faces.resize(static_cast<Eigen::Index>(nf + pc.eyes.faces.size()), 3);
  for (std::size_t f = 0; f < nf; ++f) m->faces.row(static_cast<Eigen::Index>(f)) = pc.body_faces[f].transpose();
  for (std::size_t f = 0; f < pc.eyes.faces.size(); ++f) {
    m->faces.row(static_cast<Eigen::Index>(nf + f)) = (pc.eyes.faces[f] + Eigen::Vector3i::Constant(nb)).transpose();
  }
}

/// Unified ids of a named ring of a region whose first vertex is body vertex `base`.
std::vector<int> ring_of(const Region& r, int base, const std::string& name) {
  std::vector<int> ids;
  for (int i : r.rings.at(name)) ids.push_back(base + i);
  return ids;
}

tc::FrankModel::KeypointConvention body_keypoints(const Pieces& pc) {
  tc::FrankModel::KeypointConvention body = convention(kBodyKeypoints, "body", 0.25, 3.0);
  add_centroid(&body, ring_of(pc.covers[0], pc.cover_start[1], "nose"), "");
  add_centroid(&body, ring_of(pc.body_only, 0, "neck_01"), "");
  for (const std::string side : {"r", "l"}) {
    add_centroid(&body, ring_of(pc.body_only, 0, "upperarm_" + side), "upperarm_" + side);
    add_centroid(&body, ring_of(pc.body_only, 0, "lowerarm_" + side), "lowerarm_" + side);
    const int cover = side == "l" ? 1 : 2;
    add_centroid(&body, ring_of(pc.covers[cover], pc.cover_start[cover + 1], "hand_" + side), "hand_" + side);
  }
  add_centroid(&body, ring_of(pc.body_only, 0, "pelvis"), "");
  for (const std::string side : {"r", "l"}) {
    for (const char* j : {"thigh_", "calf_", "foot_"}) add_centroid(&body, ring_of(pc.body_only, 0, j + side), j + side);
  }
  body.torso = {1, 2, 5, 8, 9, 12};  // neck, shoulders, mid-hip, hips
  return body;
}

tc::FrankModel::KeypointConvention hand_keypoints(const Pieces& pc, int h) {
  const std::string side = h == 0 ? "l" : "r";
  tc::FrankModel::KeypointConvention c = convention(h == 0 ? kLeftHandKeypoints : kRightHandKeypoints, "hands", 0.03, 0.4);
  const Region& r = pc.covers[1 + h];
  const int base = pc.cover_start[2 + h];
  add_centroid(&c, ring_of(r, base, "hand_" + side), "hand_" + side);
  for (const char* f : kFingers) {
    for (int k = 1; k <= 3; ++k) {
      const std::string joint = std::string(f) + "_0" + std::to_string(k) + "_" + side;
      add_centroid(&c, ring_of(r, base, joint), joint);
    }
    add_centroid(&c, ring_of(r, base, std::string(f) + "_tip_" + side), std::string("tip:") + f);
  }
  return c;
}

tc::FrankModel::KeypointConvention face_keypoints(const Pieces& pc) {
  tc::FrankModel::KeypointConvention face = convention(kFaceKeypoints, "face", 0.03, 0.4);
  const int face_vertices = static_cast<int>(pc.covers[0].vertices.size());
  for (int k = 0; k < 12; ++k) {
    // Three vertices of the skull above the seam or of the chin; the last two, the eyes.
    std::vector<int> ids;
    for (int i = 0; i < 3; ++i) ids.push_back(pc.cover_start[1] + 8 + (7 * k + 5 * i) % (face_vertices - 8));
    if (k >= 10) ids = {pc.num_body() + 8 * (k - 10), pc.num_body() + 8 * (k - 10) + 2};  // the centre of an eye
    add_centroid(&face, ids, "");
  }
  return face;
}

/// Limits of every pose block: the body's, the face's free joints and each hand's (in the hand
/// part's own frame).
void add_limits(const Pieces& pc, tc::FrankModel* m) {
  m->limits.push_back(block_limits("body_pose", body_limits(pc.body_joints, pc.hands[0].joints)));
  Limits face_limits;
  for (const char* n : {"jaw", "eye_l", "eye_r"}) {
    const auto b = box(kFaceLimitsDeg.at(n));
    face_limits.frames.push_back(Mat3::Identity());
    face_limits.lower.push_back(b[0]);
    face_limits.upper.push_back(b[1]);
  }
  m->limits.push_back(block_limits("face_pose", face_limits));
  for (int h = 0; h < 2; ++h) {
    std::vector<Vec3> local;
    for (Eigen::Index j = 0; j < m->parts[2 + h].joints.rows(); ++j) local.push_back(m->parts[2 + h].joints.row(j));
    const char* block = h == 0 ? "left_hand_pose" : "right_hand_pose";
    m->limits.push_back(block_limits(block, hand_limits(local, h == 0 ? 'l' : 'r')));
  }
}

}  // namespace

tc::FrankModel make_small_frank(double hand_frame_turn_deg) {
  Pieces pieces;
  cut(&pieces);
  tc::FrankModel m;
  add_parts(pieces, hand_frame_turn_deg, &m);
  add_blending(pieces, &m);
  layout(&m);
  m.keypoint_conventions = {body_keypoints(pieces), hand_keypoints(pieces, 0), hand_keypoints(pieces, 1),
                            face_keypoints(pieces)};
  add_limits(pieces, &m);
  m.finalize();
  return m;
}

std::shared_ptr<const tc::FrankModel> small_frank() {
  static const std::shared_ptr<const tc::FrankModel> model = std::make_shared<const tc::FrankModel>(make_small_frank());
  return model;
}

tc::FrankKeypointSet keypoints_at(const tc::FrankModel& model, const std::string& name, const Eigen::VectorXd& params) {
  const tc::FrankModel::KeypointConvention* c = model.convention(name);
  if (c == nullptr) throw std::invalid_argument("small_frank: no convention " + name);
  tc::FrankKeypointSet s;
  s.name = c->name;
  s.group = c->group;
  s.torso = c->torso;
  s.regressor.row_begin.assign(c->indptr.begin(), c->indptr.end());
  s.regressor.point_ids = c->ids;
  s.regressor.weights = c->weights;
  const int k = s.regressor.num_keypoints();
  s.targets = tc::KeypointErrorFunction::Targets::Zero(k, 3);
  s.confidences = Eigen::VectorXd::Ones(k);
  const tc::RowMatrixX3d p = points_at(model, params, s.regressor.point_ids);
  for (int r = 0; r < k; ++r) {
    for (int e = s.regressor.row_begin[r]; e < s.regressor.row_begin[r + 1]; ++e) {
      s.targets.row(r) += s.regressor.weights[e] * p.row(e);
    }
  }
  return s;
}

std::vector<tc::FrankKeypointSet> all_keypoints_at(const tc::FrankModel& model, const Eigen::VectorXd& params) {
  std::vector<tc::FrankKeypointSet> out;
  for (const char* c : {kBodyKeypoints, kLeftHandKeypoints, kRightHandKeypoints, kFaceKeypoints}) {
    out.push_back(keypoints_at(model, c, params));
  }
  return out;
}

Eigen::VectorXd plausible_params(const tc::FrankModel& model, std::uint32_t seed, double spread,
                                 const Eigen::Vector3d& root, const Eigen::Vector3d& translation) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::normal_distribution<double> normal(0.0, 0.5);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(model.num_params());
  for (const tc::FrankModel::BlockLimits& bl : model.limits) {
    const tc::ParameterBlock& b = model.block(bl.block);
    for (int j = 0; j < b.size / 3; ++j) {
      Vec3 theta = Vec3::Zero();
      for (int a = 0; a < 3; ++a) {
        const double lo = std::max(bl.lower[3 * j + a], -spread), hi = std::min(bl.upper[3 * j + a], spread);
        const double u = lo < hi ? lo + (hi - lo) * unit(rng) : 0.5 * (bl.lower[3 * j + a] + bl.upper[3 * j + a]);
        theta += u * bl.axis(j, a);
      }
      x.segment<3>(b.offset + 3 * j) = theta;
    }
  }
  x.segment<3>(model.block("body_pose").offset) = root;
  x.segment<3>(model.block("translation").offset) = translation;
  for (const char* id : {"body_identity", "face_identity", "hand_identity"}) {
    const tc::ParameterBlock& b = model.block(id);
    for (int i = 0; i < b.size; ++i) x[b.offset + i] = normal(rng);
  }
  const tc::ParameterBlock& e = model.block("expression");
  for (int i = 0; i < e.size; ++i) x[e.offset + i] = 0.1 + 0.8 * unit(rng);
  return x;
}

tc::RowMatrixX3d points_at(const tc::FrankModel& model, const Eigen::VectorXd& params,
                           const std::vector<std::int32_t>& ids) {
  tc::RowMatrixX3d p(static_cast<Eigen::Index>(ids.size()), 3);
  model.evaluate(params.data(), ids, p.data(), nullptr);
  return p;
}

tc::RowMatrixX3d skin_at(const tc::FrankModel& model, const Eigen::VectorXd& params) {
  std::vector<std::int32_t> ids(static_cast<std::size_t>(model.parts[tc::FrankModel::kBody].num_vertices()));
  for (std::size_t i = 0; i < ids.size(); ++i) ids[i] = static_cast<std::int32_t>(i);
  return points_at(model, params, ids);
}

int body_joint(const tc::FrankModel& model, const std::string& name) {
  return index_of(model.joint_names[tc::FrankModel::kBody], name);
}

}  // namespace tc_test

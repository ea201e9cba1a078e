#include "solver/hand_sides.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

namespace tc {
namespace {

constexpr const char* kWrist[2] = {"hand_l", "hand_r"};
constexpr const char* kElbow[2] = {"lowerarm_l", "lowerarm_r"};
constexpr const char* kSide[2] = {"left", "right"};

int side_of(const std::string& joint, const char* const (&names)[2]) {
  return joint == names[0] ? 0 : joint == names[1] ? 1 : -1;
}

bool seen(const KeypointSet& s, int k) {
  return k >= 0 && k < s.confidences.size() && s.confidences[k] > 0 && s.targets.row(k).allFinite();
}

std::string metres(double d) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f m", d);
  return buf;
}

// The body keypoints' wrists and elbows, summed over the body sets that see them.
struct BodyJoints {
  Eigen::Vector3d sum[2][2] = {{Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()},
                               {Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()}};  // [wrist, elbow][side]
  int count[2][2] = {{0, 0}, {0, 0}};
};

// Where the body says one side's hand is: its wrist keypoint, else its elbow (a forearm away).
struct Anchor {
  std::optional<Eigen::Vector3d> at;
  double near = 0.0, far = 0.0;
  const char* what = "wrist";
};

struct HandSet {
  int set = -1;                      // index into the sets
  int side = -1;                     // 0 left, 1 right: the side it was given as
  Eigen::Vector3d wrist = Eigen::Vector3d::Zero();  // its wrist keypoint, else the mean of its seen ones
  bool from_centroid = false;
  std::optional<double> d[2];        // distance to each side's anchor, by side
  bool wrong = false;                // at the other side's anchor, not at its own
  bool in_place = false;             // at its own side's anchor, nearer it than the other
  bool usable = true;                // has a seen wrist, or at least 3 seen keypoints
};

// The frame's hand sets judged against the body, and what has been changed so far.
struct HandSides {
  const FitModel& model;
  std::vector<KeypointSet>& sets;
  const HandSideOptions& options;
  BodyJoints body;
  Anchor anchor[2];
  std::vector<HandSet> hands;
  HandSideChanges changes;
};

std::string where(const HandSet& h, const std::string& name, const Anchor (&anchor)[2]) {
  auto from = [&](int side) {
    return h.d[side] ? metres(*h.d[side]) + " from the body's " + kSide[side] + " " + anchor[side].what
                     : std::string("the body's ") + kSide[side] + " wrist and elbow not seen";
  };
  return name + (h.from_centroid ? "'s keypoints (its wrist not seen), on average: " : "'s wrist: ") + from(h.side) +
         ", " + from(1 - h.side);
}

// A body set's first n keypoints: each seen wrist and elbow into the sums of its side.
void add_body_set(const FitModel::KeypointConvention& conv, const KeypointSet& s, int n, BodyJoints* body) {
  for (int k = 0; k < n; ++k) {
    if (!seen(s, k)) continue;
    for (int kind = 0; kind < 2; ++kind) {
      const int side = side_of(conv.joints[k], kind == 0 ? kWrist : kElbow);
      if (side < 0) continue;
      body->sum[kind][side] += s.targets.row(k).transpose();
      ++body->count[kind][side];
    }
  }
}

// Set i, a hand set over its first n keypoints: its side and where its wrist is (none for a
// convention without a wrist).
std::optional<HandSet> hand_set(const FitModel::KeypointConvention& conv, const KeypointSet& s, int i, int n) {
  HandSet h;
  h.set = i;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  int seen_count = 0, wrist = -1;
  for (int k = 0; k < n; ++k) {
    if (side_of(conv.joints[k], kWrist) >= 0) {
      h.side = side_of(conv.joints[k], kWrist);
      wrist = k;
    }
    if (seen(s, k)) {
      mean += s.targets.row(k).transpose();
      ++seen_count;
    }
  }
  if (h.side < 0) return std::nullopt;
  if (seen(s, wrist)) {
    h.wrist = s.targets.row(wrist).transpose();
  } else if (seen_count >= 3) {
    h.wrist = mean / seen_count;
    h.from_centroid = true;
  } else {
    h.usable = false;  // given, but too few keypoints to judge
  }
  return h;
}

// The body's wrists and elbows and the hand sets, from every set of a known convention.
void gather(HandSides* f) {
  for (std::size_t i = 0; i < f->sets.size(); ++i) {
    const KeypointSet& s = f->sets[i];
    const FitModel::KeypointConvention* conv = f->model.convention(s.name);
    if (conv == nullptr) continue;
    const int n = std::min<int>(static_cast<int>(conv->joints.size()), static_cast<int>(s.targets.rows()));
    if (s.group == "body") {
      add_body_set(*conv, s, n, &f->body);
    } else if (s.group == "hands") {
      if (std::optional<HandSet> h = hand_set(*conv, s, static_cast<int>(i), n)) f->hands.push_back(*h);
    }
  }
}

// Each side's anchor: the mean of the body's wrists there, else of its elbows (wider gates).
void place_anchors(HandSides* f) {
  const BodyJoints& b = f->body;
  for (int side = 0; side < 2; ++side) {
    if (b.count[0][side] > 0) {
      f->anchor[side] = Anchor{b.sum[0][side] / b.count[0][side], f->options.near_m, f->options.far_m, "wrist"};
    } else if (b.count[1][side] > 0) {
      f->anchor[side] =
          Anchor{b.sum[1][side] / b.count[1][side], f->options.elbow_near_m, f->options.elbow_far_m, "elbow"};
    }
  }
}

// A hand is a forearm from its elbow: whether h is from that side's elbow (none: not seen). The
// elbows tell swapped hands from a body whose wrist keypoints are swapped (elbows right, hands
// right): then each hand is still a forearm from its own side's elbow, and is left alone.
std::optional<bool> within_forearm(const HandSides& f, const HandSet& h, int side, double slack) {
  if (f.body.count[1][side] == 0) return std::nullopt;
  return (h.wrist - f.body.sum[1][side] / f.body.count[1][side]).norm() < f.options.elbow_near_m + slack;
}

// h's distances to the anchors, and whether it is on the wrong side or in place.
void judge(const HandSides& f, HandSet* h) {
  const double slack = h->from_centroid ? f.options.centroid_slack_m : 0.0;
  double ratio[2] = {0.0, 0.0};  // distance over the near gate: below 1 is at that side
  for (int side = 0; side < 2; ++side) {
    if (!f.anchor[side].at) continue;
    h->d[side] = (h->wrist - *f.anchor[side].at).norm();
    ratio[side] = *h->d[side] / (f.anchor[side].near + slack);
  }
  const int own = h->side, other = 1 - h->side;
  const std::optional<bool> at_own_elbow = within_forearm(f, *h, own, slack),
                            at_other_elbow = within_forearm(f, *h, other, slack);
  // Its own side must be seen: a side the body does not see cannot say the hand is not there.
  h->wrong = h->d[other] && ratio[other] < 1.0 && h->d[own] && *h->d[own] > f.anchor[own].far + slack &&
             at_other_elbow.value_or(true) && !at_own_elbow.value_or(false);
  h->in_place = h->d[own] && ratio[own] < 1.0 && (!h->d[other] || ratio[own] < ratio[other]);
}

std::string name_of(const HandSides& f, const HandSet& h) { return f.sets[h.set].name; }

// Whether h lies within the far gate of that side's anchor.
bool near_side(const HandSides& f, const HandSet& h, int side) {
  const double slack = h.from_centroid ? f.options.centroid_slack_m : 0.0;
  return h.usable && h.d[side] && *h.d[side] < f.anchor[side].far + slack;
}

// The last hand set given for the side other than h's (none: nullptr).
const HandSet* other_hand(const HandSides& f, const HandSet& h) {
  const HandSet* other = nullptr;
  for (const HandSet& g : f.hands) {
    if (g.side != h.side) other = &g;
  }
  return other;
}

// a's and b's keypoints trade sets.
void swap_pair(HandSides* f, const HandSet& a, const HandSet& b, const std::string& why) {
  KeypointSet& sa = f->sets[a.set];
  KeypointSet& sb = f->sets[b.set];
  std::swap(sa.targets, sb.targets);
  std::swap(sa.confidences, sb.confidences);
  f->changes.fitted_as[sa.name] = sb.name;
  f->changes.fitted_as[sb.name] = sa.name;
  f->changes.messages.push_back(sa.name + " and " + sb.name + " swapped: " + why);
}

// Both hands on one side (h wrong, `other` there): a second copy of the other hand (a
// detector's duplicate, median gap of their seen keypoints within duplicate_m) is left out; two
// different hands there are left as given.
void drop_second_copy(HandSides* f, const HandSet& h, const HandSet& other) {
  KeypointSet& s = f->sets[h.set];
  const KeypointSet& o = f->sets[other.set];
  std::vector<double> gaps;
  for (int k = 0; k < s.targets.rows(); ++k) {
    if (seen(s, k) && seen(o, k)) gaps.push_back((s.targets.row(k) - o.targets.row(k)).norm());
  }
  std::nth_element(gaps.begin(), gaps.begin() + static_cast<std::ptrdiff_t>(gaps.size() / 2), gaps.end());
  if (gaps.size() >= 3 && gaps[gaps.size() / 2] < f->options.duplicate_m) {
    s.confidences.setZero();
    f->changes.messages.push_back(s.name + " left out: " + where(h, s.name, f->anchor) + ", and it repeats " +
                                  name_of(*f, other) + " (median " + metres(gaps[gaps.size() / 2]) + " apart)");
  } else {
    f->changes.messages.push_back(s.name + " left as given, although " + where(h, s.name, f->anchor) + ", and " +
                                  name_of(*f, other) + " is given too");
  }
}

// A wrong hand h with a set of the same layout on the other side: swapped with it when that one
// is wrong too, too sparse to judge, or near h's side; else both are on one side.
void swap_or_keep(HandSides* f, const HandSet& h, const HandSet& other) {
  if (other.wrong || !other.usable || (!other.in_place && near_side(*f, other, h.side))) {
    swap_pair(f, h, other, where(h, name_of(*f, h), f->anchor) + "; " +
                               (other.usable ? where(other, name_of(*f, other), f->anchor)
                                             : name_of(*f, other) + " has too few keypoints to say"));
    return;
  }
  drop_second_copy(f, h, other);
}

// A lone wrong hand h, fitted as the other side's hand: the model's hand convention of the same
// layout whose wrist is that side's, when no set of it is given.
void relabel(HandSides* f, const HandSet& h) {
  KeypointSet& s = f->sets[h.set];
  const FitModel::KeypointConvention* partner = nullptr;
  for (const FitModel::KeypointConvention& c : f->model.keypoint_conventions) {
    if (c.group != "hands" || static_cast<int>(c.indptr.size()) - 1 != s.targets.rows()) continue;
    bool other_wrist = false, given = false;
    for (const std::string& j : c.joints) other_wrist |= side_of(j, kWrist) == 1 - h.side;
    for (const KeypointSet& t : f->sets) given |= t.name == c.name;
    if (other_wrist && !given) partner = &c;
  }
  if (partner == nullptr) return;
  const std::string old = s.name;
  s.name = partner->name;
  s.regressor.row_begin.assign(partner->indptr.begin(), partner->indptr.end());
  s.regressor.point_ids = partner->ids;
  s.regressor.weights = partner->weights;
  f->changes.fitted_as[old] = s.name;
  f->changes.messages.push_back(old + " fitted as " + s.name + ": " + where(h, old, f->anchor));
}

// What is done about a wrong hand h not yet moved: swapped, left out or kept with its other-side
// set of the same layout; relabelled when it has no other-side set; else nothing.
void settle(HandSides* f, const HandSet& h) {
  if (!h.wrong || f->changes.fitted_as.count(name_of(*f, h))) return;
  const HandSet* other = other_hand(*f, h);
  if (other == nullptr) {
    relabel(f, h);
  } else if (f->sets[other->set].targets.rows() == f->sets[h.set].targets.rows()) {
    swap_or_keep(f, h, *other);
  }
}

}  // namespace

HandSideChanges fix_hand_sides(const FitModel& model, std::vector<KeypointSet>* sets,
                               const HandSideOptions& options) {
  HandSides f{model, *sets, options, {}, {}, {}, {}};
  gather(&f);
  place_anchors(&f);
  if (f.hands.empty() || (!f.anchor[0].at && !f.anchor[1].at)) return f.changes;
  for (HandSet& h : f.hands) {
    if (h.usable) judge(f, &h);
  }
  for (const HandSet& h : f.hands) settle(&f, h);
  return std::move(f.changes);
}

void report_as_given(const HandSideChanges& changes, FrameResult* result) {
  result->input_changes = changes.messages;
  if (changes.fitted_as.empty()) return;
  const auto positions = result->keypoint_positions;
  const auto distances = result->keypoint_distances;
  const auto missing = result->missing_keypoints;
  for (const auto& [given, fitted] : changes.fitted_as) {
    if (given == fitted) continue;
    result->keypoint_positions.erase(given);
    result->keypoint_distances.erase(given);
    result->missing_keypoints.erase(given);
  }
  for (const auto& [given, fitted] : changes.fitted_as) {
    if (positions.count(fitted)) result->keypoint_positions[given] = positions.at(fitted);
    if (distances.count(fitted)) result->keypoint_distances[given] = distances.at(fitted);
    if (missing.count(fitted)) result->missing_keypoints[given] = missing.at(fitted);
  }
  // A relabelled set's new name is no longer one the caller gave.
  for (const auto& [given, fitted] : changes.fitted_as) {
    if (changes.fitted_as.count(fitted)) continue;
    result->keypoint_positions.erase(fitted);
    result->keypoint_distances.erase(fitted);
    result->missing_keypoints.erase(fitted);
  }
}

}  // namespace tc

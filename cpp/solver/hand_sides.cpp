#include "solver/hand_sides.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>
#include <utility>

#include <Eigen/Core>

namespace tc {
namespace {

constexpr const char* kWrist[2] = {"hand_l", "hand_r"};
constexpr const char* kElbow[2] = {"lowerarm_l", "lowerarm_r"};
constexpr const char* kSide[2] = {"left", "right"};

int side_of(const std::string& joint, const char* const (&names)[2]) {
  return joint == names[0] ? 0 : joint == names[1] ? 1 : -1;
}

bool seen(const FrankKeypointSet& s, int k) {
  return k >= 0 && k < s.confidences.size() && s.confidences[k] > 0 && s.targets.row(k).allFinite();
}

std::string metres(double d) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f m", d);
  return buf;
}

// Where the body says one side's hand is: its wrist keypoint, else its elbow (a forearm away).
struct Anchor {
  std::optional<Eigen::Vector3d> at;
  double near = 0.0, far = 0.0;
  const char* what = "wrist";
};

struct HandSet {
  int set = -1;                      // index into the sets
  int side = -1;                     // 0 left, 1 right: the side it was given as
  Eigen::Vector3d wrist;             // its wrist keypoint, else the mean of its seen keypoints
  bool from_centroid = false;
  std::optional<double> d[2];        // distance to each side's anchor, by side
  bool wrong = false;                // at the other side's anchor, not at its own
  bool in_place = false;             // at its own side's anchor, nearer it than the other
  bool usable = true;                // has a seen wrist, or at least 3 seen keypoints
};

std::string where(const HandSet& h, const std::string& name, const Anchor (&anchor)[2]) {
  auto from = [&](int side) {
    return h.d[side] ? metres(*h.d[side]) + " from the body's " + kSide[side] + " " + anchor[side].what
                     : std::string("the body's ") + kSide[side] + " wrist and elbow not seen";
  };
  return name + (h.from_centroid ? "'s keypoints (its wrist not seen), on average: " : "'s wrist: ") + from(h.side) +
         ", " + from(1 - h.side);
}

}  // namespace

HandSideChanges fix_hand_sides(const FrankModel& model, std::vector<FrankKeypointSet>* sets,
                               const HandSideOptions& options) {
  HandSideChanges changes;
  std::vector<std::string>& messages = changes.messages;
  // The body's wrists and elbows, averaged over the body sets that see them.
  Eigen::Vector3d sum[2][2] = {{Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()},
                               {Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()}};  // [wrist, elbow][side]
  int count[2][2] = {{0, 0}, {0, 0}};
  std::vector<HandSet> hands;
  for (std::size_t i = 0; i < sets->size(); ++i) {
    const FrankKeypointSet& s = (*sets)[i];
    const FrankModel::KeypointConvention* conv = model.convention(s.name);
    if (conv == nullptr) continue;
    const int n = std::min<int>(static_cast<int>(conv->joints.size()), static_cast<int>(s.targets.rows()));
    if (s.group == "body") {
      for (int k = 0; k < n; ++k) {
        if (!seen(s, k)) continue;
        for (int kind = 0; kind < 2; ++kind) {
          const int side = side_of(conv->joints[k], kind == 0 ? kWrist : kElbow);
          if (side < 0) continue;
          sum[kind][side] += s.targets.row(k).transpose();
          ++count[kind][side];
        }
      }
    } else if (s.group == "hands") {
      HandSet h;
      h.set = static_cast<int>(i);
      Eigen::Vector3d mean = Eigen::Vector3d::Zero();
      int seen_count = 0, wrist = -1;
      for (int k = 0; k < n; ++k) {
        if (side_of(conv->joints[k], kWrist) >= 0) {
          h.side = side_of(conv->joints[k], kWrist);
          wrist = k;
        }
        if (seen(s, k)) {
          mean += s.targets.row(k).transpose();
          ++seen_count;
        }
      }
      if (h.side < 0) continue;
      if (seen(s, wrist)) {
        h.wrist = s.targets.row(wrist).transpose();
      } else if (seen_count >= 3) {
        h.wrist = mean / seen_count;
        h.from_centroid = true;
      } else {
        h.usable = false;  // given, but too few keypoints to judge
      }
      hands.push_back(h);
    }
  }
  Anchor anchor[2];
  for (int side = 0; side < 2; ++side) {
    if (count[0][side] > 0) {
      anchor[side] = Anchor{sum[0][side] / count[0][side], options.near_m, options.far_m, "wrist"};
    } else if (count[1][side] > 0) {
      anchor[side] = Anchor{sum[1][side] / count[1][side], options.elbow_near_m, options.elbow_far_m, "elbow"};
    }
  }
  if (hands.empty() || (!anchor[0].at && !anchor[1].at)) return changes;
  // A hand is a forearm from its elbow. The elbows tell swapped hands from a body whose wrist
  // keypoints are swapped (elbows right, hands right): then each hand is still a forearm from its
  // own side's elbow, and is left alone.
  auto within_forearm = [&](const HandSet& h, int side, double slack) -> std::optional<bool> {
    if (count[1][side] == 0) return std::nullopt;
    return (h.wrist - sum[1][side] / count[1][side]).norm() < options.elbow_near_m + slack;
  };
  for (HandSet& h : hands) {
    if (!h.usable) continue;
    const double slack = h.from_centroid ? options.centroid_slack_m : 0.0;
    double ratio[2] = {0.0, 0.0};  // distance over the near gate: below 1 is at that side
    for (int side = 0; side < 2; ++side) {
      if (!anchor[side].at) continue;
      h.d[side] = (h.wrist - *anchor[side].at).norm();
      ratio[side] = *h.d[side] / (anchor[side].near + slack);
    }
    const int own = h.side, other = 1 - h.side;
    const std::optional<bool> at_own_elbow = within_forearm(h, own, slack), at_other_elbow = within_forearm(h, other, slack);
    // Its own side must be seen: a side the body does not see cannot say the hand is not there.
    h.wrong = h.d[other] && ratio[other] < 1.0 && h.d[own] && *h.d[own] > anchor[own].far + slack &&
              at_other_elbow.value_or(true) && !at_own_elbow.value_or(false);
    h.in_place = h.d[own] && ratio[own] < 1.0 && (!h.d[other] || ratio[own] < ratio[other]);
  }
  auto name = [&](const HandSet& h) { return (*sets)[h.set].name; };
  auto near_side = [&](const HandSet& h, int side) {   // within the far gate of that side's anchor
    const double slack = h.from_centroid ? options.centroid_slack_m : 0.0;
    return h.usable && h.d[side] && *h.d[side] < anchor[side].far + slack;
  };
  auto swap_sets = [&](const HandSet& a, const HandSet& b, const std::string& why) {
    FrankKeypointSet& sa = (*sets)[a.set];
    FrankKeypointSet& sb = (*sets)[b.set];
    std::swap(sa.targets, sb.targets);
    std::swap(sa.confidences, sb.confidences);
    changes.fitted_as[sa.name] = sb.name;
    changes.fitted_as[sb.name] = sa.name;
    messages.push_back(sa.name + " and " + sb.name + " swapped: " + why);
  };
  for (const HandSet& h : hands) {
    if (!h.wrong || changes.fitted_as.count(name(h))) continue;
    FrankKeypointSet& s = (*sets)[h.set];
    const HandSet* other = nullptr;
    for (const HandSet& g : hands) {
      if (g.side != h.side) other = &g;
    }
    if (other != nullptr && (*sets)[other->set].targets.rows() == s.targets.rows()) {
      if (other->wrong || !other->usable || (!other->in_place && near_side(*other, h.side))) {
        swap_sets(h, *other, where(h, s.name, anchor) + "; " +
                                 (other->usable ? where(*other, name(*other), anchor)
                                                : name(*other) + " has too few keypoints to say"));
        continue;
      }
      // Both on one side. A second copy of the other hand (a detector's duplicate) is left out;
      // two different hands there are left as given.
      const FrankKeypointSet& o = (*sets)[other->set];
      std::vector<double> gaps;
      for (int k = 0; k < s.targets.rows(); ++k) {
        if (seen(s, k) && seen(o, k)) gaps.push_back((s.targets.row(k) - o.targets.row(k)).norm());
      }
      std::nth_element(gaps.begin(), gaps.begin() + static_cast<std::ptrdiff_t>(gaps.size() / 2), gaps.end());
      if (gaps.size() >= 3 && gaps[gaps.size() / 2] < options.duplicate_m) {
        s.confidences.setZero();
        messages.push_back(s.name + " left out: " + where(h, s.name, anchor) + ", and it repeats " + name(*other) +
                           " (median " + metres(gaps[gaps.size() / 2]) + " apart)");
      } else {
        messages.push_back(s.name + " left as given, although " + where(h, s.name, anchor) + ", and " + name(*other) +
                           " is given too");
      }
      continue;
    }
    if (other != nullptr) continue;
    // Fitted as the other side's hand: the model's hand convention of the same layout whose
    // wrist is that side's.
    const FrankModel::KeypointConvention* partner = nullptr;
    for (const FrankModel::KeypointConvention& c : model.keypoint_conventions) {
      if (c.group != "hands" || static_cast<int>(c.indptr.size()) - 1 != s.targets.rows()) continue;
      bool other_wrist = false, given = false;
      for (const std::string& j : c.joints) other_wrist |= side_of(j, kWrist) == 1 - h.side;
      for (const FrankKeypointSet& t : *sets) given |= t.name == c.name;
      if (other_wrist && !given) partner = &c;
    }
    if (partner == nullptr) continue;
    const std::string old = s.name;
    s.name = partner->name;
    s.regressor.row_begin.assign(partner->indptr.begin(), partner->indptr.end());
    s.regressor.point_ids = partner->ids;
    s.regressor.weights = partner->weights;
    changes.fitted_as[old] = s.name;
    messages.push_back(old + " fitted as " + s.name + ": " + where(h, old, anchor));
  }
  return changes;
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

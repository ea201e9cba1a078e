// Are a frame's keypoints a person in metres, in their conventions' layouts? Judged from the
// body's own proportions (model/keypoint_bones.h), where every source enters the fit:
//   * scale: the median over the seen long bones (>= kMinScaleBoneM) of observed / model length.
//     Another unit (feet, decimetres, inches, centimetres, millimetres) puts it outside the range
//     below (a fit is refused, naming the likely unit);
//   * dispersion: the median |log(r / median r)| over all seen bones. One person's bones agree;
//     points in another convention's layout or order (BODY_25 read as BODY_25B, a hand reversed)
//     make bones of unrelated points, whose ratios scatter. Noisy detections scatter too (webcam
//     hands reach 1.0 in a frame), so one frame's dispersion refuses nothing: the capture
//     pipeline judges its median over frames (pipeline/input_plausibility.py), and a single
//     frame's misread layout shows in its residuals (solver/result_check.h);
//   * another reading: when the set's points, read as another convention of the same size (BODY_25
//     for BODY_25B) or in reverse order (a hand), give bones that agree far better than as given
//     (dispersion below kBetterLayoutRatio of the given one), the fit carries a warning naming it
//     (on real captures the given reading is never beaten by less than 0.58; misreads by 0.02-0.2);
//   * the spread (median distance from the median point) against the model's rest keypoints: a
//     convention without bones (the face) is judged by it closely, the others coarsely;
//   * a point far from the median of its set's others (a stray detection) is left out, named;
//   * two sets holding the same points (one array under two conventions' names) are refused.
// bench/bench_checks.py measures good data (both real captures, the synthetic settings) against
// every threshold; docs/reliability.md lists what a user sees.
#pragma once

#include <limits>
#include <string>
#include <vector>

#include "model/fit_model.h"
#include "solver/keypoint_set.h"

namespace tc {

// Scale ranges: body bones (24-42 cm) stay within [0.6, 1.4] on real captures; hands' long bones
// (6-10 cm) reach 2.6 on webcam hands. Feet (3.28), decimetres, inches and smaller units fall outside.
constexpr double kMinBodyScale = 0.5, kMaxBodyScale = 2.0;
constexpr double kMinScale = 0.35, kMaxScale = 3.0;   // hands
constexpr double kMinScaleBoneM = 0.06;   // bones the scale is judged on (shorter ones drown in noise)
constexpr int kMinScaleBones = 3;
constexpr double kMaxDispersion = 0.33;   // of the median over a capture's frames (input_plausibility.py)
constexpr double kMinSpreadScale = 1.0 / 3.0, kMaxSpreadScale = 3.0;  // bone-less sets: expressions stay well within
constexpr double kMinCoarseSpreadScale = 0.1, kMaxCoarseSpreadScale = 10.0;  // sets with bones: any pose stays within
constexpr int kMinBones = 4;          // fewer seen bones (or points, for the spread) tell nothing
constexpr int kMinLayoutBones = 6;    // bones both readings must have to be compared
constexpr double kBetterLayoutRatio = 0.4, kBetterLayoutMargin = 0.12;
constexpr double kStrayExtent = 2.0;  // x the convention's extent (times the scale) from the median: no part of it

/// What one set's seen points say about themselves (NaN: not judged).
struct SetPlausibility {
  int bones = 0;  // bones with both ends seen
  double scale = std::numeric_limits<double>::quiet_NaN();
  double dispersion = std::numeric_limits<double>::quiet_NaN();
  double spread_scale = std::numeric_limits<double>::quiet_NaN();  // median radius against the model's
  std::vector<int> stray;                                          // keypoints far from the others
  std::vector<std::string> worst;                                  // the bones furthest off, for messages
  std::string better_layout;  // another convention's name, or "reversed", whose reading fits far better
  double better_dispersion = std::numeric_limits<double>::quiet_NaN();
  double given_dispersion = std::numeric_limits<double>::quiet_NaN();
};
SetPlausibility judge_set(const FitModel& model, const KeypointSet& set);

/// Why a set (of `group`) is not a person in metres: a wrong unit, named (empty: plausible, or
/// not judged).
std::string set_problem(const std::string& name, const std::string& group, const SetPlausibility& p);

/// The warning of a set with a far better reading (empty: none).
std::string layout_warning(const std::string& name, const SetPlausibility& p);

/// What a set whose bones disagree (dispersion beyond kMaxDispersion) says: "the bone lengths
/// disagree ...: these points do not look like <name>'s layout or order ...".
std::string layout_problem(const std::string& name, const SetPlausibility& p);

/// FitError naming a wrong unit, or one set of points under two names; stray points are left
/// out (confidence 0) and named in the returned warnings, as is a far better reading. Sets of conventions the model
/// does not know are not judged.
std::vector<std::string> check_keypoint_sets(const FitModel& model, std::vector<KeypointSet>* sets);

}  // namespace tc

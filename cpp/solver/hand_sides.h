// Hands given on the wrong side, fixed before the fit: detectors (and triangulations that trust
// them) mix up left and right, and a hand fitted on the wrong side drags the wrist across the
// body unnoticed (docs/solver.md). Each hand set's wrist is compared with the body's wrists.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "model/fit_model.h"
#include "solver/frame_solver.h"
#include "solver/keypoint_set.h"

namespace tc {

struct HandSideOptions {
  double near_m = 0.10;  // a hand's wrist this close to a body wrist belongs to it
  double far_m = 0.20;   // and this far from its own side's body wrist does not belong there
  // A side whose body wrist is not seen is judged by its elbow, a forearm (0.22-0.30 m) away.
  double elbow_near_m = 0.36;
  double elbow_far_m = 0.50;
  // A hand whose wrist keypoint is missing is placed by the mean of its seen keypoints (at least
  // 3), which lies up to a hand's length from the wrist: both gates grow by this much.
  double centroid_slack_m = 0.12;
  double duplicate_m = 0.03;  // two sets whose keypoints lie this close (median) are one hand
};

/// What fix_hand_sides changed: one message per change, and for each set whose keypoints now sit
/// in another set (swapped, or relabelled), the name they were given under -> the set's name.
struct HandSideChanges {
  std::vector<std::string> messages;
  std::map<std::string, std::string> fitted_as;
};

/// A hand set is on the wrong side when its wrist keypoint lies within near_m of the body's
/// other wrist, beyond far_m from its own side's wrist, and the elbows, where seen, agree: within
/// elbow_near_m of the other side's, beyond it from its own's (else it is the body's wrist
/// keypoints that are swapped, and the hands are left alone). A side whose body wrist is not seen
/// is judged by its elbow (elbow_near_m, elbow_far_m); a hand whose wrist is not seen, by the mean
/// of its keypoints, with centroid_slack_m more on every gate. A side the body does not see at
/// all (neither wrist nor elbow) judges nothing. Then:
///  - the other side's set is wrong too, or near this one's side, or has too few keypoints to
///    judge: the two sets' keypoints are swapped;
///  - no set for the other side given: this one becomes that side's set (the model's regressor of
///    that side's convention);
///  - the other side's set there and this one coincides with it (median distance of their seen
///    keypoints within 3 cm): a second copy of that hand, left out (confidences set to 0);
///  - else (two hands on one side): left as given, with a message.
/// Hands near both body wrists (hands together), sets with fewer than 3 seen keypoints, and
/// frames whose body keypoints see neither wrists nor elbows are left as they are.
HandSideChanges fix_hand_sides(const FitModel& model, std::vector<KeypointSet>* sets,
                               const HandSideOptions& options = HandSideOptions());

/// The result's per-keypoint reports (positions, distances, missing counts) under the names the
/// keypoints were given under, and the messages in its input_changes: a caller finds its own
/// keypoints where it put them, fitted to the hand the messages name.
void report_as_given(const HandSideChanges& changes, FrameResult* result);

}  // namespace tc

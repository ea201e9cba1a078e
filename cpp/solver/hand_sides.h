// Hands given on the wrong side. Hand detectors mix up left and right (MediaPipe's handedness
// flips from frame to frame), and other people's triangulations pass that on. Fitted as given,
// a hand on the wrong side pulls the wrist across the body: on synthetic frames with both hands
// swapped the fitted wrists end 0.6-1.2 m off and the body's MPJPE 100-170 mm, with nothing to
// say so. Each hand set's wrist keypoint is compared with the body keypoints' wrists.
#pragma once

#include <string>
#include <vector>

#include "model/frank_model.h"
#include "solver/frank_fit.h"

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
};

/// A hand set is on the wrong side when its wrist keypoint lies within near_m of the body's
/// other wrist and beyond far_m from its own side's wrist (or that one is not seen), and the
/// elbows, where seen, agree: within elbow_near_m of the other side's, beyond it from its own's
/// (else it is the body's wrist keypoints that are swapped, and the hands are left alone). A side whose
/// body wrist is not seen is judged by its elbow (elbow_near_m, elbow_far_m); a hand whose wrist
/// is not seen, by the mean of its keypoints, with centroid_slack_m more on every gate. Then:
///  - both hands wrong: their keypoints are swapped;
///  - one hand wrong, the other side's set absent: it becomes that side's set (the model's
///    regressor of that side's convention);
///  - one hand wrong while the other side's set is there: it repeats that hand, and is left out
///    (its confidences set to 0).
/// Hands near both body wrists (hands together), sets with fewer than 3 seen keypoints, and
/// frames whose body keypoints see neither wrists nor elbows are left as they are. Returns one message per change, naming the
/// sets and the distances.
std::vector<std::string> fix_hand_sides(const FrankModel& model, std::vector<FrankKeypointSet>* sets,
                                        const HandSideOptions& options = HandSideOptions());

}  // namespace tc

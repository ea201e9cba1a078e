"""`TriangulationOptions`: every threshold of the triangulation, with its default and why."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass
class TriangulationOptions:
    # --- detections -------------------------------------------------------------------------
    min_confidence: float = 0.2
    """Detections below this confidence are ignored (OpenPose's low-confidence points are mostly
    guesses; Pose2Sim uses 0.3, we keep a few more and let RANSAC judge them)."""

    # --- per-keypoint robust triangulation --------------------------------------------------
    inlier_threshold_px: float = 25.0
    """RANSAC inlier threshold (image pixels). A wrong detection (the other leg, a bystander) is
    typically 50+ px off; real detector noise plus calibration error is 5-20 px (lab video at
    1920 px, webcams at 1280 px). Measured on the two real captures: 20 px drops too many good
    views (Pose2Sim's demo: 25 mm from Pose2Sim's own 3D, 28% of caliscope's body points
    missing), 30-40 px keeps worse ones (reprojection median over 8 px); 25 px sits between."""
    max_hypotheses: int = 64
    """Minimal 2-view hypotheses per point: all view pairs when there are at most this many,
    else this many pairs drawn at random (seeded, the same for every point)."""
    seed: int = 0
    refine_iterations: int = 3
    """Levenberg-Marquardt iterations on the reprojection error after the linear start (it has
    converged to 1e-8 m after 2 on synthetic data: the DLT start is close)."""
    refine_in_image_pixels: bool = True
    """Refine on undistorted points but map each residual to image pixels with the distortion's
    local Jacobian at the detection, so the cost is (to first order) the image-space error, in
    which the detector's noise is isotropic. False: plain undistorted-pixel error."""
    confidence_error_px: float = 10.0
    """Scale of the reprojection error in the output confidence: c_err = 1 / (1 + (rms/this)^2)."""

    # --- association of people across views -------------------------------------------------
    use_source_ids: bool = False
    """When every detection of a frame has an id, group by id instead of by geometry. Off by
    default: OpenPose's --tracking ids, like most 2D trackers', are per video, not shared by the
    cameras. Only for ids from a multi-view tracker; even then each id group is checked by ray
    affinity (every pair of its views must reach association_min_affinity where they share
    keypoints) and a frame with a group that fails falls back to geometry."""
    association_ray_distance_m: float = 0.15
    """Two views' rays of one keypoint of one person pass within a few cm; the affinity of a pair
    of detections is the mean over shared keypoints of max(0, 1 - distance / this)."""
    association_min_affinity: float = 0.4
    """Detections are grouped only when the mean affinity between all their views is at least
    this (average linkage: every view must agree with every other one, a cycle check)."""
    association_min_common: int = 3
    """Keypoints two detections must share for their affinity to count."""

    # --- identities over frames -------------------------------------------------------------
    track_max_distance_m: float = 0.5
    """A person keeps the id of the nearest track within this distance (between the centroids of
    the body keypoints both have)."""
    track_max_gap_frames: int = 10
    """An id unseen for more frames than this is retired."""

    # --- left/right consistency -------------------------------------------------------------
    fix_hand_sides: bool = True
    """Swap a view's left/right hand detections when they fit the other wrist clearly better."""
    fix_body_sides: bool = True
    """Swap a view's left/right body points (per mirror pair, so a whole-body flip too) when both
    swapped points become inliers and the unswapped pair was not."""
    side_swap_ratio: float = 0.5
    """A hand swap needs the swapped distance below this fraction of the unswapped one."""

    # --- camera check -----------------------------------------------------------------------
    check_cameras: bool = True
    camera_max_median_px: float = 50.0
    """A camera is excluded when its leave-one-out median reprojection error exceeds this...
    (real, sound rigs measure 12-37 px leave-one-out; a camera rotated by 5 degrees 100+ px)"""
    camera_max_ratio: float = 3.0
    """...and this many times the median of the other cameras' (both, so that a noisy capture
    where every camera is at 20 px keeps its cameras)."""
    camera_check_max_frames: int = 100
    """Frames (evenly spread) the camera check triangulates; it costs one triangulation per
    camera, so long sequences are subsampled."""
    camera_check_min_points: int = 20
    """Matched keypoint detections a camera needs (of points >= 2 other cameras agree on) to be
    judged by its error and rotation."""
    camera_max_rotation_deg: float = 3.0
    """A camera is excluded when the rotation that best aligns its rays with the points of the
    other cameras (robust fit, leave-one-out, confirmed against the others without one more
    camera each when >= 4 cameras are active; with 3, rotations are not judged). Measured:
    sound Pose2Sim cameras 0.4-1.8 degrees, a camera rotated by 5 degrees about any axis 4.0-5.8
    (roll included); caliscope's close-up webcams disagree among themselves by up to 3.5 degrees
    in roll against some pairs, hence 3 rather than 2."""
    camera_check_match_fraction: float = 0.2
    """The check matches a camera's detections to people of the other cameras within this
    fraction of its image diagonal (median keypoint distance; loose, so a camera a few degrees
    off is still matched and judged)."""
    camera_max_unmatched: float = 0.5
    """A camera whose detections matched no one in more than this fraction of the frames where
    the other cameras see someone in its image is excluded."""

    def __post_init__(self) -> None:
        for name in ("inlier_threshold_px", "association_ray_distance_m", "track_max_distance_m",
                     "camera_max_median_px", "camera_max_ratio", "confidence_error_px",
                     "camera_max_rotation_deg", "camera_check_match_fraction", "camera_max_unmatched"):
            if not getattr(self, name) > 0:
                raise ValueError(f"options.{name}: must be > 0, got {getattr(self, name)!r}")
        if not 0 <= self.min_confidence < 1:
            raise ValueError(f"options.min_confidence: must be in [0, 1), got {self.min_confidence!r}")
        if self.max_hypotheses < 1:
            raise ValueError(f"options.max_hypotheses: must be >= 1, got {self.max_hypotheses!r}")
        if self.refine_iterations < 0:
            raise ValueError(f"options.refine_iterations: must be >= 0, got {self.refine_iterations!r}")
        if not 0 < self.side_swap_ratio <= 1:
            raise ValueError(f"options.side_swap_ratio: must be in (0, 1], got {self.side_swap_ratio!r}")

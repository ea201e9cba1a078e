"""Robust multi-view triangulation of 2D keypoint detections (docs in each module).

    from totalcapture.triangulation import triangulate_sequence, TriangulationOptions
    result = triangulate_sequence(cameras, detections)          # cameras: [Camera], DetectionSequence
    for person in result.frames[frame]:
        person.keypoints["body25b"]                              # (25, 4) x, y, z (m), confidence

Modules: views (batched camera geometry), dlt (weighted linear triangulation), ransac (which
views agree), refine (LM on reprojection error), robust (the three together, per point),
batch (input checks, undistortion, the point arrays), associate (people across views and
frames), hand_sides (left/right swaps), passes (the body pass and the final pass), camera_check
(bad calibrations), triangulate (all).
"""
from .camera_check import CameraCheck, check_cameras
from .options import TriangulationOptions
from .robust import PointEstimates, triangulate_points
from .triangulate import Person3D, TriangulationResult, triangulate_sequence
from .views import Observations, ViewGeometry

__all__ = ["CameraCheck", "Observations", "Person3D", "PointEstimates", "TriangulationOptions",
           "TriangulationResult", "ViewGeometry", "check_cameras", "triangulate_points",
           "triangulate_sequence"]

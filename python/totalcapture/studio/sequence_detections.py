"""2D keypoint detections of a rendered frame, as a detector would give them: the true keypoints
projected through each camera (with its distortion), Gaussian pixel noise, points missing at
random, confidences, and what the cameras could not see (outside the image, or occluded).

Occlusion is a ray cast from the camera to the keypoint through the frame's scene (person and
room): the keypoint is seen when the first surface on the way lies beyond it or within a
tolerance of it. Joint keypoints sit inside a limb, so their tolerance is about a limb's radius
(the limb's own skin is always in front of them); surface keypoints (nose, eyes, face contour,
fingertips) get a small one.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Optional, Sequence

import numpy as np

from ..cameras.camera import Camera
from ..cameras.detections import Person2D
from ..keypoints.regressors import load_convention
from .render import RayCaster

JOINT_DEFINITIONS = ("joint", "mean_of_joints")
DETECTED_CONVENTIONS = ("body25", "hand21_left", "hand21_right", "face70")
GROUP_OF = {"body25": "body", "body25b": "body", "hand21_left": "hands", "hand21_right": "hands", "face70": "face"}


@dataclass(frozen=True)
class DetectionOptions:
    noise_px: float = 3.0                  # sd of the Gaussian pixel noise of a seen keypoint
    missing: float = 0.1                   # chance a keypoint is left out at random
    occluded: str = "keep"                 # occluded keypoints: "keep" (guessed: noisier, less sure) or "drop"
    occluded_noise_factor: float = 2.0     # their noise sd is this x noise_px
    confidence: tuple[float, float] = (0.8, 0.08)   # mean, sd of a seen keypoint's confidence
    occluded_confidence_factor: float = 0.5
    joint_tolerance_m: tuple[float, float] = (0.12, 0.02)     # body, hands: a joint's limb radius
    surface_tolerance_m: tuple[float, float] = (0.03, 0.012)  # body, hands/face: surface points
    conventions: tuple[str, ...] = DETECTED_CONVENTIONS

    def __post_init__(self) -> None:
        if self.noise_px < 0 or not 0 <= self.missing < 1:
            raise ValueError(f"detections: noise_px must be >= 0 and missing in [0, 1), got {self.noise_px}, "
                             f"{self.missing}")
        if self.occluded not in ("keep", "drop"):
            raise ValueError(f"detections: occluded must be 'keep' or 'drop', got {self.occluded!r}")
        unknown = [c for c in self.conventions if c not in GROUP_OF]
        if unknown:
            raise ValueError(f"detections: conventions {unknown} are not written to OpenPose JSON "
                             f"(choose from {', '.join(GROUP_OF)})")


def occlusion_tolerances(convention: str, options: DetectionOptions) -> np.ndarray:
    """(K,) metres: how far the first surface on the way may lie from each keypoint."""
    hands = GROUP_OF[convention] != "body"
    tol = []
    for k in load_convention(convention)["keypoints"]:
        joint = any(d in k["definition"] for d in JOINT_DEFINITIONS)
        tol.append((options.joint_tolerance_m if joint else options.surface_tolerance_m)[int(hands)])
    return np.array(tol)


def in_image(camera: Camera, points: np.ndarray, uv: np.ndarray, margin: float = 0.25) -> np.ndarray:
    """(K,) in front of the camera, projecting inside the image, and (so the distortion polynomial
    cannot fold a far-off point back in) with an ideal pinhole projection near the image."""
    w, h = camera.size
    x = camera.to_camera(points)
    front = x[:, 2] > 1e-6
    ideal = np.full((len(points), 2), np.nan)
    ideal[front] = (x[front, :2] / x[front, 2:]) @ camera.K[:2, :2].T + camera.K[:2, 2]
    near = (ideal[:, 0] > -margin * w) & (ideal[:, 0] < (1 + margin) * w) \
        & (ideal[:, 1] > -margin * h) & (ideal[:, 1] < (1 + margin) * h)
    inside = (uv[:, 0] >= 0) & (uv[:, 0] <= w - 1) & (uv[:, 1] >= 0) & (uv[:, 1] <= h - 1)
    return front & near & inside


def unoccluded(casters: Sequence[RayCaster], camera: Camera, points: np.ndarray, tolerance: np.ndarray) -> np.ndarray:
    """(K,) the first surface from the camera towards each point lies beyond it or within
    `tolerance` of it."""
    c = camera.centre
    d = (points - c).astype(np.float32)
    t = np.full(len(points), np.inf)
    for caster in casters:
        t = np.minimum(t, caster.cast(c, d)[0])
    hit = c + np.where(np.isfinite(t), t, 0.0)[:, None] * d.astype(np.float64)
    return (t >= 1.0) | (np.linalg.norm(hit - points, axis=1) <= tolerance)


@dataclass
class FrameDetections:
    people: dict[str, list[Person2D]]        # camera -> [the person] (or [] when nothing was detected)
    visible: dict[str, np.ndarray]           # convention -> (C, K) in the image and not occluded
    detected: dict[str, np.ndarray]          # convention -> (C, K) written as a detection


def detect_frame(cameras: Sequence[Camera], keypoints: Mapping[str, np.ndarray], casters: Sequence[RayCaster],
                 rng: np.random.Generator, options: DetectionOptions = DetectionOptions(),
                 tolerances: Optional[Mapping[str, np.ndarray]] = None) -> FrameDetections:
    """Detections of one frame's true keypoints {convention: (K, 3)} in every camera."""
    o = options
    tolerances = tolerances or {c: occlusion_tolerances(c, o) for c in o.conventions}
    people: dict[str, list[Person2D]] = {}
    visible = {c: np.zeros((len(cameras), len(keypoints[c])), dtype=bool) for c in o.conventions}
    detected = {c: np.zeros_like(v) for c, v in visible.items()}
    for i, cam in enumerate(cameras):
        kp = {}
        for conv in o.conventions:
            X = np.asarray(keypoints[conv], dtype=np.float64)
            uv = cam.project(X)
            inside = in_image(cam, X, uv)
            seen = inside & unoccluded(casters, cam, X, tolerances[conv])
            n = len(X)
            sd = np.where(seen, o.noise_px, o.noise_px * o.occluded_noise_factor)
            noisy = uv + rng.normal(size=(n, 2)) * sd[:, None]
            conf = np.clip(rng.normal(o.confidence[0], o.confidence[1], size=n), 0.05, 0.99)
            conf = np.where(seen, conf, conf * o.occluded_confidence_factor)
            keep = inside & (rng.random(n) >= o.missing)
            if o.occluded == "drop":
                keep &= seen
            # Noise can push a point just over the border; a detector reports only pixels it has.
            w, h = cam.size
            keep &= (noisy[:, 0] >= 0) & (noisy[:, 0] <= w - 1) & (noisy[:, 1] >= 0) & (noisy[:, 1] <= h - 1)
            a = np.concatenate([noisy, conf[:, None]], axis=1)
            a[~keep] = np.nan
            visible[conv][i], detected[conv][i] = seen, keep
            if keep.any():
                kp[conv] = a
        people[cam.name] = [Person2D(kp)] if kp else []
    return FrameDetections(people, visible, detected)

"""Adam's training captures: studio people (clothes, hair, a shape outside Frank's bases) in a few
poses each, seen by the depth sensors, with noisy keypoints (METHOD.md 4: 70 people x 5 frames).

Everything comes from fixed seed streams: person `seed` (studio.ground_truth.dress_person), pose
`[seed, 60 + frame]`, keypoint noise `[seed, 70 + frame]`, sensor noise `[seed, 80 + frame]`; the
training people (AdamOptions.training_seeds) and the held-out ones never meet the benchmarks'.
The ground-truth person is kept beside each frame for the build report only; nothing learns from it.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..model.builder.asset_context import AssetContext
from ..model.frank_model import FrankModel
from ..pointcloud.cloud import PointCloud
from ..pointcloud.depth_backprojection import backproject_depth
from ..studio import CaptureOptions, Studio, is_person
from ..studio.ground_truth import DressedPerson, GroundTruthPerson, dress_person
from ..synthetic.pose_sampler import SamplerOptions, sample_params
from .options import AdamOptions

FIT_CONVENTIONS = ("body25", "hand21_left", "hand21_right", "face70")   # what the registration fits
GROUP_OF = {"body25": "body", "body25b": "body", "coco19": "body", "mediapipe33": "body",
            "hand21_left": "hands", "hand21_right": "hands", "face70": "face"}


@dataclass
class TrainingFrame:
    seed: int
    frame: int
    keypoints: dict[str, np.ndarray]      # convention -> (K, 4) x, y, z, confidence: the detections
    cloud: PointCloud                     # the merged depth sensors (floor, boxes and all)
    truth: GroundTruthPerson              # the build report's, never learned from
    clean_cloud: Optional[np.ndarray] = None  # (M, 3) the person's points before the sensor noise (the report's)


def training_pose(frank: FrankModel, seed: int, frame: int, options: AdamOptions) -> np.ndarray:
    """Frank's parameters of frame `frame` of person `seed` (the identity is the person's)."""
    rng = np.random.default_rng([seed, 60 + frame])
    x = sample_params(frank, rng, SamplerOptions(pose_spread=options.pose_spread))
    x[frank.block("translation")] = [rng.uniform(-0.25, 0.25), rng.uniform(-0.25, 0.25), 0.0]
    return x


def noisy_keypoints(clean: dict[str, np.ndarray], rng: np.random.Generator, sigma_m: dict) -> dict[str, np.ndarray]:
    """(K, 4) per convention: the true keypoints plus Gaussian noise by group, confidence 0.6-1."""
    out = {}
    for name, k in clean.items():
        noisy = k + rng.normal(scale=sigma_m.get(GROUP_OF.get(name, "body"), 0.01), size=k.shape)
        out[name] = np.concatenate([noisy, rng.uniform(0.6, 1.0, size=(len(k), 1))], axis=1)
    return out


class TrainingStudio:
    """The studio that films the training people: depth sensors only (no colour cameras)."""

    def __init__(self, frank: FrankModel, ctx: AssetContext, options: AdamOptions):
        self.frank, self.ctx, self.options = frank, ctx, options
        self.studio = Studio.default(n_colour=0, depth_scale=options.depth_scale)

    def person(self, seed: int) -> DressedPerson:
        return dress_person(self.frank, self.ctx, seed)

    def frame(self, person: DressedPerson, seed: int, frame: int, with_clean: bool = False) -> TrainingFrame:
        truth = person.standing(training_pose(self.frank, seed, frame, self.options))
        capture = self.studio.capture(truth, seed * 100 + 80 + frame,
                                      CaptureOptions(colour_images=False, depth_colour=False))
        kp = noisy_keypoints(truth.keypoints, np.random.default_rng([seed, 70 + frame]),
                             self.options.keypoint_sigma_m)
        clean = None
        if with_clean:
            clouds = [backproject_depth(d, cam, labels=lab, source=f"clean:{cam.name}")
                      for d, cam, lab in zip(capture.depth_clean, capture.depth_cameras, capture.depth_labels)]
            points = np.concatenate([c.points[is_person(c.labels)] for c in clouds])
            clean = points
        person_points = capture.merged.points[is_person(capture.merged.labels)]
        truth.meta["person_points"] = person_points
        return TrainingFrame(seed, frame, kp, capture.merged, truth, clean)

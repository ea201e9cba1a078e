"""Silhouette accuracy of a fitted mesh: render it into the studio's colour cameras with the same
Embree ray caster that made the ground-truth silhouettes, and compare pixel by pixel.

The metric (METHOD.md section 6 names the paper's "silhouette accuracy" as the overlap of the
rendered fitted mesh with the person's silhouette, without a formula): per camera image,

    IoU = |G ∩ F| / |G ∪ F|

G the ground-truth silhouette (pixels where the person is the first surface hit), F the fitted
mesh's (pixels where it is the first hit). Both are rendered with the static scene (floor and
clutter) in place, so a box in front of the person hides the same pixels of both, and feet below
the floor are clipped alike. Recall |G ∩ F| / |G| and precision |G ∩ F| / |F| are kept too:
IoU alone does not tell a too-thin fit (clothes and hair not modelled) from a too-fat one.
Images where G ∪ F is empty (the person outside the view) have no score (NaN) and are left out
of every mean.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from ..cameras.camera import Camera
from ..studio.render import CameraRays, RayCaster
from ..studio.scene import Label, SceneMesh, is_person

FIT_LABEL = Label.SKIN     # any person label: the fitted mesh is what is_person() picks out


class SilhouetteRenderer:
    """Renders meshes' silhouettes into a fixed set of cameras, with fixed occluders (the static
    scene) and each camera's pixel rays computed once."""

    def __init__(self, cameras: Sequence[Camera], occluders: Sequence[SceneMesh] = (),
                 rays: Optional[Sequence[CameraRays]] = None):
        self.cameras = list(cameras)
        # Occluders that are labelled as the person would count as silhouette: refuse them.
        for m in occluders:
            if len(m.labels) and is_person(m.labels).any():
                raise ValueError(f"silhouette renderer: occluder {m.name!r} has person labels")
        self.occluders = list(occluders)
        self.rays = list(rays) if rays is not None else [CameraRays.of(c) for c in self.cameras]
        if len(self.rays) != len(self.cameras):
            raise ValueError(f"silhouette renderer: {len(self.rays)} ray sets for {len(self.cameras)} cameras")

    @classmethod
    def for_capture(cls, studio, capture) -> "SilhouetteRenderer":
        """The cameras and static scene of a StudioCapture made by `studio` (a Studio), reusing the
        studio's cached rays, so the fitted silhouettes are rendered exactly as the ground truth."""
        return cls(capture.colour_cameras, studio.scene, [studio.rays(c)[1] for c in capture.colour_cameras])

    def render(self, vertices: np.ndarray, faces: np.ndarray) -> list[np.ndarray]:
        """(H, W) bool per camera: the pixels where the mesh is the first surface hit."""
        mesh = SceneMesh("fitted", vertices, faces, FIT_LABEL, (200, 160, 140))
        caster = RayCaster(self.occluders + [mesh])
        return [is_person(caster.render(cam, rays).labels) for cam, rays in zip(self.cameras, self.rays)]


@dataclass(frozen=True)
class SilhouetteOverlap:
    """Pixel counts of one camera image."""
    gt: int        # |G|
    fit: int       # |F|
    both: int      # |G ∩ F|

    @classmethod
    def of(cls, gt: np.ndarray, fit: np.ndarray) -> "SilhouetteOverlap":
        gt, fit = np.asarray(gt, dtype=bool), np.asarray(fit, dtype=bool)
        if gt.shape != fit.shape:
            raise ValueError(f"silhouettes: shapes differ, ground truth {gt.shape} vs fitted {fit.shape}")
        return cls(int(gt.sum()), int(fit.sum()), int((gt & fit).sum()))

    @property
    def union(self) -> int:
        return self.gt + self.fit - self.both

    @property
    def iou(self) -> float:
        return self.both / self.union if self.union else float("nan")

    @property
    def recall(self) -> float:
        return self.both / self.gt if self.gt else float("nan")

    @property
    def precision(self) -> float:
        return self.both / self.fit if self.fit else float("nan")


def overlaps(gt: Sequence[np.ndarray], fit: Sequence[np.ndarray]) -> list[SilhouetteOverlap]:
    """Per camera, ground-truth vs fitted silhouettes."""
    if len(gt) != len(fit):
        raise ValueError(f"silhouettes: {len(gt)} ground-truth images vs {len(fit)} fitted")
    return [SilhouetteOverlap.of(g, f) for g, f in zip(gt, fit)]


@dataclass
class OverlapStats:
    """IoU, recall and precision of many images (frames x cameras), NaN-free means and stds."""
    iou: np.ndarray           # (frames, cameras), NaN where an image has no score
    recall: np.ndarray
    precision: np.ndarray

    @classmethod
    def of(cls, per_frame: Sequence[Sequence[SilhouetteOverlap]]) -> "OverlapStats":
        def table(attr: str) -> np.ndarray:
            return np.array([[getattr(o, attr) for o in frame] for frame in per_frame], dtype=np.float64)
        return cls(table("iou"), table("recall"), table("precision"))

    def summary(self) -> dict[str, float]:
        """Means and stds (percent) over every scored image, and over frames (each frame's mean
        over its cameras), which is the spread a per-frame table like the paper's shows."""
        per_frame = _nanmean_rows(self.iou)
        return {"iou_mean": _pct(np.nanmean(self.iou)), "iou_std": _pct(np.nanstd(self.iou)),
                "iou_frame_mean": _pct(np.nanmean(per_frame)), "iou_frame_std": _pct(np.nanstd(per_frame)),
                "recall_mean": _pct(np.nanmean(self.recall)), "precision_mean": _pct(np.nanmean(self.precision)),
                "images": int(np.isfinite(self.iou).sum())}

    def per_camera(self) -> np.ndarray:
        """(cameras,) mean IoU of each camera over frames."""
        return _nanmean_rows(self.iou.T)


def _nanmean_rows(a: np.ndarray) -> np.ndarray:
    ok = np.isfinite(a)
    n = ok.sum(axis=1)
    return np.where(n > 0, np.where(ok, a, 0.0).sum(axis=1) / np.maximum(n, 1), np.nan)


def _pct(x: float) -> float:
    return float(100.0 * x)

"""The time series a run report plots, per person, from their motion (export/motion.py)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..export.motion import PersonMotion


@dataclass
class PersonSeries:
    person: int
    frames: np.ndarray                         # (F,) run frames
    fitted: np.ndarray                         # (F,) bool
    reprojection_px: dict[str, np.ndarray]     # camera -> (F,) median px, NaN where not fitted
    acceleration_mm: dict[str, np.ndarray]     # convention -> (F,) mean |Δ²x| over its keypoints, mm/frame²
    term_costs: dict[str, np.ndarray]          # term -> (F,)

    @property
    def failed_frames(self) -> np.ndarray:
        return self.frames[~self.fitted]


def keypoint_acceleration(keypoints: np.ndarray) -> np.ndarray:
    """(F,) mean over keypoints of |x[t+1] - 2 x[t] + x[t-1]| (mm per frame²) for keypoints (F, K, 3)
    in metres; NaN at the ends and wherever one of the three frames is missing."""
    out = np.full(len(keypoints), np.nan)
    if len(keypoints) >= 3:
        acc = np.linalg.norm(keypoints[2:] - 2 * keypoints[1:-1] + keypoints[:-2], axis=2) * 1e3
        with np.errstate(invalid="ignore"):
            ok = np.isfinite(acc).any(axis=1)
            out[1:-1][ok] = np.nanmean(acc[ok], axis=1)
    return out


def person_series(motion: PersonMotion) -> PersonSeries:
    return PersonSeries(person=motion.person, frames=motion.frames, fitted=motion.fitted,
                        reprojection_px=dict(sorted(motion.reprojection_px.items())),
                        acceleration_mm={c: keypoint_acceleration(k) for c, k in sorted(motion.keypoints.items())},
                        term_costs={t: c for t, c in sorted(motion.term_costs.items()) if np.nanmax(np.abs(c), initial=0) > 0})

"""The keypoints of one frame checked where every source (API, frame files, TRC, Panoptic,
triangulated detections) enters the fitter: conventions and shapes from the model file, numbers
only, confidences in [0, 1]. The points' own plausibility (metres, the convention's layout, stray
points, one set under two names) is the core's, judged by the body's proportions in
cpp/solver/keypoint_plausibility (shared with the fit_frame binary); its verdicts come back as a
FitError or as result warnings.

Missing points are NaN rows, a confidence of 0, or a negative confidence (CMU Panoptic writes -1
for an unseen joint); a confidence above 1 is an error, never a weight.
"""
from __future__ import annotations

from typing import Mapping

import numpy as np

from ..model.frank_model import FrankModel
from .fit_error import FitError

NUMERIC_KINDS = "fiu"          # float, signed and unsigned integers: not bool, complex, str, object


def _refuse_non_numbers(name: str, value) -> None:
    """Nested lists: numpy would read True as 1.0 and leave no trace of it in the dtype."""
    stack = [value]
    while stack:
        v = stack.pop()
        if isinstance(v, (list, tuple)):
            stack.extend(v)
        elif isinstance(v, (bool, np.bool_, str, bytes)):
            raise FitError(f"keypoints[{name}]: expected numbers, got {type(v).__name__} ({v!r})")


def _numeric(name: str, value) -> np.ndarray:
    """(N, 4) as float64, refusing booleans, strings and other non-numbers (numpy would turn True
    into 1.0 and '1.5' into 1.5 without a word); None entries of a list are missing points."""
    if isinstance(value, (list, tuple)):
        _refuse_non_numbers(name, value)
    a = np.asarray(value)
    if a.dtype.kind == "O":
        flat = a.ravel()
        if not all(v is None or (isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool))
                   for v in flat):
            kinds = sorted({type(v).__name__ for v in flat if v is not None})
            raise FitError(f"keypoints[{name}]: expected numbers, got {', '.join(kinds)}")
        a = np.array([np.nan if v is None else v for v in flat], dtype=np.float64).reshape(a.shape)
    elif a.dtype.kind not in NUMERIC_KINDS:
        raise FitError(f"keypoints[{name}]: expected numbers (x, y, z, confidence), got dtype {a.dtype}")
    return a.astype(np.float64)


def _confidences(name: str, a: np.ndarray) -> None:
    c = a[:, 3]
    high = np.flatnonzero(np.isfinite(c) & (c > 1.0))
    if len(high):
        raise FitError(f"keypoints[{name}]: confidences must be in [0, 1] (a detector's probability; 0 or negative "
                       f"marks a missing point), got {c[high[0]]:g} at point {high[0]}"
                       + (f" and {len(high) - 1} more above 1" if len(high) > 1 else ""))


def check_keypoints(model: FrankModel, keypoints: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The frame's keypoints, checked: convention -> (N, 4) float64 copies with every missing
    point a NaN row. FitError names what is wrong."""
    if not isinstance(keypoints, Mapping):
        raise FitError(f"keypoints: expected a dict of convention -> (N, 4) array, got {type(keypoints).__name__}")
    if not keypoints:
        raise FitError("keypoints: no convention given")
    regs = model.keypoint_regressors
    out: dict[str, np.ndarray] = {}
    for name, value in keypoints.items():
        if name not in regs:
            raise FitError(f"keypoints: unknown convention {name!r}; known: {', '.join(sorted(regs))}")
        a = _numeric(name, value)
        n = len(regs[name][0]) - 1
        if a.shape != (n, 4):
            raise FitError(f"keypoints[{name}]: expected shape ({n}, 4) (x, y, z, confidence), got {a.shape}")
        _confidences(name, a)
        a[~np.isfinite(a).all(axis=1) | ~(a[:, 3] > 0)] = np.nan      # missing: NaN, inf, confidence <= 0
        out[name] = a
    return out

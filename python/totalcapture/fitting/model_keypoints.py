"""Keypoint conventions on the stitched model: groups, torso points and the regressors it stores."""
from __future__ import annotations

import numpy as np

from ..keypoints.regressors import load_convention
from ..model.frank_model import FrankModel

GROUPS = {"hand21_left": "hands", "hand21_right": "hands", "face70": "face"}   # others: body
TORSO_WORDS = ("shoulder", "hip", "neck", "pelvis", "centre", "center")
# Plausible extent (m) of each group's keypoints: far outside means wrong units.
EXTENT_M = {"body": (0.25, 3.0), "hands": (0.03, 0.4), "face": (0.03, 0.4)}


def group_of(convention: str) -> str:
    return GROUPS.get(convention, "body")


def keypoint_regressors(model: FrankModel) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """convention -> CSR (indptr, unified ids, weights), as stored in the model file (the stitching
    writes them from data_schema/conventions)."""
    if not model.keypoint_regressors:
        raise ValueError("model: this stitched model has no keypoint regressors; rebuild it with "
                         "'totalcapture model build'")
    return model.keypoint_regressors


def torso_indices(convention: str) -> list[int]:
    table = load_convention(convention)
    return [k["index"] for k in table["keypoints"] if any(w in k["name"] for w in TORSO_WORDS)]


def regress(regressor, vertices: np.ndarray) -> np.ndarray:
    indptr, ids, w = regressor
    if len(ids) and indptr[0] == 0 and indptr[-1] == len(ids) and np.all(np.diff(indptr) > 0):
        # CSR rows are runs: sum each run (5x add.at's speed)
        return np.add.reduceat(w[:, None] * vertices[ids], indptr[:-1], axis=0).astype(np.float64, copy=False)
    rows = np.repeat(np.arange(len(indptr) - 1), np.diff(indptr))
    out = np.zeros((len(indptr) - 1, 3))
    np.add.at(out, rows, w[:, None] * vertices[ids])
    return out

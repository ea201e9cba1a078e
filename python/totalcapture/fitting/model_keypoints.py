"""Keypoint regressors of the stitched model for every convention (built once per model)."""
from __future__ import annotations

import numpy as np

from ..keypoints.regressors import build_keypoint_regressor, list_conventions, load_convention
from ..model.frank_model import FrankModel
from ..model.unified_ids import regressor_on_unified

GROUPS = {"hand21_left": "hands", "hand21_right": "hands", "face70": "face"}   # others: body
TORSO_WORDS = ("shoulder", "hip", "neck", "pelvis", "centre", "center")
# Plausible extent (m) of each group's keypoints: far outside means wrong units.
EXTENT_M = {"body": (0.25, 3.0), "hands": (0.03, 0.4), "face": (0.03, 0.4)}


def group_of(convention: str) -> str:
    return GROUPS.get(convention, "body")


def keypoint_regressors(model: FrankModel) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """convention -> CSR (indptr, unified ids, weights): stored in the model file."""
    if model.keypoint_regressors:
        return model.keypoint_regressors
    cache = getattr(model, "_keypoint_regressors", None)
    if cache is None:
        cache = {}
        for name in list_conventions():
            cache[name] = regressor_on_unified(model, *build_keypoint_regressor(name))
        model._keypoint_regressors = cache
    return cache


def torso_indices(convention: str) -> list[int]:
    table = load_convention(convention)
    return [k["index"] for k in table["keypoints"] if any(w in k["name"] for w in TORSO_WORDS)]


def regress(regressor, vertices: np.ndarray) -> np.ndarray:
    indptr, ids, w = regressor
    rows = np.repeat(np.arange(len(indptr) - 1), np.diff(indptr))
    out = np.zeros((len(indptr) - 1, 3))
    np.add.at(out, rows, w[:, None] * vertices[ids])
    return out

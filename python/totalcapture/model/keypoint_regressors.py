"""The keypoint regressors a stitched model stores, and applying one to its vertices."""
from __future__ import annotations

import numpy as np

from .frank_model import FrankModel


def keypoint_regressors(model: FrankModel) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """convention -> CSR (indptr, unified ids, weights), as stored in the model file (the stitching
    writes them from data_schema/conventions)."""
    if not model.keypoint_regressors:
        raise ValueError("model: this stitched model has no keypoint regressors; rebuild it with "
                         "'totalcapture model build'")
    return model.keypoint_regressors


def regress(regressor, vertices: np.ndarray) -> np.ndarray:
    """(K, 3) keypoints of (N_U, 3) unified vertices by a CSR regressor of `keypoint_regressors`."""
    indptr, ids, w = regressor
    if len(ids) and indptr[0] == 0 and indptr[-1] == len(ids) and np.all(np.diff(indptr) > 0):
        # CSR rows are runs: sum each run (5x add.at's speed)
        return np.add.reduceat(w[:, None] * vertices[ids], indptr[:-1], axis=0).astype(np.float64, copy=False)
    rows = np.repeat(np.arange(len(indptr) - 1), np.diff(indptr))
    out = np.zeros((len(indptr) - 1, 3))
    np.add.at(out, rows, w[:, None] * vertices[ids])
    return out

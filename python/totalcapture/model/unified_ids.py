"""Map keypoint definitions over MakeHuman base-mesh vertex ids onto the stitched model's points.

Unified vertex u is base vertex u for the skin (u < 13380); the face's helper geometry
(eyeballs, teeth, tongue) follows in the face part's order.
"""
from __future__ import annotations

import numpy as np

from .frank_model import FrankModel


def base_to_unified(frank: FrankModel) -> dict[int, int]:
    face = frank.parts["face"]
    nb = frank.parts["body"].num_vertices
    src = face.extra_arrays["source_vertex_ids"]
    helpers = np.nonzero(face.extra_arrays["body_vertex_ids"] < 0)[0]
    return {int(src[p]): nb + k for k, p in enumerate(helpers)}


def regressor_on_unified(frank: FrankModel, indptr: np.ndarray, base_ids: np.ndarray,
                         weights: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A CSR keypoint regressor over base-mesh ids, re-indexed onto unified vertex ids."""
    nb = frank.parts["body"].num_vertices
    helper = base_to_unified(frank)
    out = np.empty(len(base_ids), dtype=np.int32)
    for i, b in enumerate(np.asarray(base_ids)):
        if b < nb:
            out[i] = b
        elif int(b) in helper:
            out[i] = helper[int(b)]
        else:
            raise ValueError(f"keypoint regressor: base vertex {b} is not part of the stitched model")
    return np.asarray(indptr, np.int32), out, np.asarray(weights, np.float64)

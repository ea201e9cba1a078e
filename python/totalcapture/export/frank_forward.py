"""Frank's own forward for many frames: the C++ core (the same one the fits were made with)."""
from __future__ import annotations

from typing import Optional

import numpy as np

from ..model.frank_model import FrankModel


def core_model(model: FrankModel):
    """The C++ stitched model loaded from `model`'s file, once per model object."""
    core = getattr(model, "_export_core", None)
    if core is None:
        from .. import _core
        if not model.metadata.get("path"):
            raise ValueError("model: load the stitched model with FrankModel.load(path) to export with it")
        core = _core.FrankModel.load(str(model.metadata["path"]))
        model._export_core = core
    return core


def forward_frames(model: FrankModel, params: np.ndarray, vertex_ids: Optional[np.ndarray] = None) -> np.ndarray:
    """(F, N, 3) unified vertices (all, or `vertex_ids`) for each row of params (F, P)."""
    core = core_model(model)
    sel = slice(None) if vertex_ids is None else vertex_ids
    return np.array([np.asarray(core.forward(x))[sel] for x in params])

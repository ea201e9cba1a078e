"""A person's parameters over a run as one NPZ (numpy's zip of arrays, no pickles): exact.

    motion = load_motion("export/p0.npz")            # checks data_schema/export_npz.schema.json
    vertices = motion.mesh(model, frame=120)         # FrankModel.forward of that frame's fit

Arrays (F frames of the run, NaN where the person was not fitted): frames, time_s, fitted,
params (F, P) (Frank's whole parameter vector), one array per parameter block (pose blocks
(F, joints, 3) angle-axis radians, the others (F, size)), term_costs (F, terms),
keypoints.<convention> (F, K, 3) and residual_m.<convention> (F, K) (metres), reprojection_px
(F, cameras), and metadata: a JSON string (the run, the model and its key, the frame rate, the
block layout, the names of terms and cameras, each frame's status and notes).
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..io.atomic_file import atomic_path
from ..model.frank_model import FrankModel
from ..model.model_key import model_key
from ..schemas import validate, validate_written
from .motion import PersonMotion

NPZ_VERSION = (1, 0)


def npz_arrays(model: FrankModel, motion: PersonMotion, run_info: dict) -> dict[str, np.ndarray]:
    terms = sorted(motion.term_costs)
    cams = sorted(motion.reprojection_px)
    F = motion.num_frames
    out = {"frames": motion.frames.astype(np.int64), "time_s": motion.times.astype(np.float64),
           "fitted": motion.fitted.copy(), "params": motion.params.copy(),
           "term_costs": np.stack([motion.term_costs[t] for t in terms], axis=1) if terms else np.zeros((F, 0)),
           "reprojection_px": np.stack([motion.reprojection_px[c] for c in cams], axis=1) if cams else np.zeros((F, 0))}
    for b in model.blocks:
        v = motion.params[:, model.block(b["name"])]
        out[b["name"]] = v.reshape(F, -1, 3) if b["name"].endswith("pose") else v
    for conv in sorted(motion.keypoints):
        out[f"keypoints.{conv}"] = motion.keypoints[conv]
        out[f"residual_m.{conv}"] = motion.residuals_m[conv]
    meta = {"format": "totalcapture-motion", "format_version": list(NPZ_VERSION), "person": motion.person,
            **run_info, "model_key": model_key(model), "frame_rate": motion.frame_rate,
            "frame_rate_source": motion.frame_rate_source, "units": "metre",
            "axes": {"up": "+Z", "forward": "-Y", "left": "+X", "handedness": "right"},
            "rotation": "angle-axis, radians, local to the parent joint (Frank's parameters)",
            "blocks": [{"name": b["name"], "offset": b["offset"], "size": b["size"]} for b in model.blocks],
            "term_names": terms, "cameras": cams, "conventions": sorted(motion.keypoints),
            "status": list(motion.status), "notes": {str(k): v for k, v in motion.notes.items()}}
    validate_written(meta, "export_npz", "npz metadata (being written)")
    out["metadata"] = np.array(json.dumps(meta))
    return out


def write_npz(path: str | os.PathLike, model: FrankModel, motion: PersonMotion, run_info: dict) -> Path:
    path = Path(path)
    arrays = npz_arrays(model, motion, run_info)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays)
    return path


@dataclass
class MotionFile:
    path: Path
    metadata: dict
    arrays: dict[str, np.ndarray]

    @property
    def frames(self) -> np.ndarray:
        return self.arrays["frames"]

    @property
    def fitted(self) -> np.ndarray:
        return self.arrays["fitted"]

    def params(self, frame: int) -> np.ndarray:
        """(P,) Frank's parameters fitted at run frame `frame`; ValueError if not fitted there."""
        rows = np.flatnonzero(self.frames == frame)
        if not len(rows):
            raise ValueError(f"{self.path}: frame {frame} is not in the run ({self.frames[0]}..{self.frames[-1]})")
        if not self.fitted[rows[0]]:
            raise ValueError(f"{self.path}: frame {frame}: the person was not fitted there ({self.metadata['status'][rows[0]]})")
        return self.arrays["params"][rows[0]].copy()

    def mesh(self, model: FrankModel, frame: int) -> np.ndarray:
        """(N_U, 3) the fitted mesh at `frame`, posed by `model` (checked to be the run's)."""
        if self.metadata["model_key"] != model_key(model):
            raise ValueError(f"{self.path}: model_key: written with another model version "
                             f"({self.metadata['model_key']}) than {model.metadata.get('path', 'the model given')}")
        return model.forward(self.params(frame))


def load_motion(path: str | os.PathLike) -> MotionFile:
    """An NPZ written by write_npz, checked; ValueError names the file and what is wrong."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError) as e:
        raise ValueError(f"{path}: not a readable NPZ: {e}") from None
    if "metadata" not in arrays:
        raise ValueError(f"{path}: metadata: missing (not a totalcapture motion file)")
    try:
        meta = json.loads(str(arrays.pop("metadata")))
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: metadata: not JSON: {e}") from None
    validate(meta, "export_npz", str(path))
    if tuple(meta["format_version"]) > NPZ_VERSION:
        raise ValueError(f"{path}: format_version: {meta['format_version']} is newer than this reader")
    for name in ("frames", "fitted", "params", "time_s"):
        if name not in arrays:
            raise ValueError(f"{path}: {name}: missing")
    size = sum(b["size"] for b in meta["blocks"])
    if arrays["params"].shape != (len(arrays["frames"]), size):
        raise ValueError(f"{path}: params: shape {arrays['params'].shape}, expected ({len(arrays['frames'])}, {size})")
    return MotionFile(path=path, metadata=meta, arrays=arrays)

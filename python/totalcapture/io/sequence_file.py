"""Rendered synthetic sequences (studio.sequence): the manifest sequence.json
(data_schema/sequence.schema.json) and the ground truth ground_truth.npz beside it.

    truth = read_sequence("seq/")                  # manifest checked, arrays checked
    skin = truth.skin(model, 10)                   # (N_U, 3) the true surface of frame index 10
    verts = truth.model_vertices(model, 10)        # model.forward(params): what the params give

Ground truth arrays (F frames, C cameras in the manifest's order, K keypoints of a convention):
  frames (F,) int64              frame numbers (video frame i and detection files of frame frames[i])
  params (F, P) float64          the model's parameters, blocks as in the manifest
  residual (N_U, 3) float64      rest-pose shape outside the model's bases (zero: none)
  keypoints_<conv> (F, K, 3)     true 3D keypoints (metres) regressed from the true skin
  visible_<conv> (F, C, K) bool  inside the image and not occluded
  detected_<conv> (F, C, K) bool written as a detection
Vertices are not stored: `skin` and `model_vertices` recompute them with the model.
"""
from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..schemas import validate_written
from .atomic_file import atomic_path, write_text
from .text_files import read_versioned_json

SCHEMA = "sequence"
FORMAT = "totalcapture-sequence"
SEQUENCE_VERSION = (1, 0)
MANIFEST = "sequence.json"
GROUND_TRUTH = "ground_truth.npz"


def file_digest(path: str | os.PathLike, length: int = 16) -> str:
    """The first `length` hex digits of a file's SHA-256 (which model a sequence belongs to)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()[:length]


def write_manifest(folder: str | os.PathLike, manifest: Mapping[str, Any]) -> None:
    """Validated, then written whole (it is the last file a render writes: its presence says done)."""
    path = Path(folder) / MANIFEST
    data = json.loads(json.dumps(manifest))
    validate_written(data, SCHEMA, f"{path} (being written)")
    write_text(path, json.dumps(data, indent=1))


def write_ground_truth(folder: str | os.PathLike, arrays: Mapping[str, np.ndarray]) -> None:
    with atomic_path(Path(folder) / GROUND_TRUTH) as tmp:
        np.savez_compressed(tmp, **{k: np.asarray(v) for k, v in arrays.items()})


@dataclass
class SequenceTruth:
    folder: Path
    manifest: dict[str, Any]
    frames: np.ndarray
    params: np.ndarray
    residual: np.ndarray
    keypoints: dict[str, np.ndarray] = field(default_factory=dict)
    visible: dict[str, np.ndarray] = field(default_factory=dict)
    detected: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def cameras(self) -> list[str]:
        return list(self.manifest["cameras"])

    def path(self, key: str) -> Path:
        """A file or folder the manifest names (calibration, detections, videos, images, ground_truth)."""
        rel = self.manifest["files"].get(key)
        if rel is None:
            raise ValueError(f"{self.folder / MANIFEST}: files/{key}: this sequence has none")
        return self.folder / rel

    def check_model(self, model) -> None:
        """Refuse a model with another parameter layout than the sequence's."""
        where = self.folder / MANIFEST
        if self.params.shape[1] != model.num_params or self.residual.shape[0] != model.num_vertices:
            raise ValueError(f"{where}: model: the sequence has {self.params.shape[1]} parameters and "
                             f"{self.residual.shape[0]} vertices, the model {model.num_params} and "
                             f"{model.num_vertices}")
        blocks = [(b["name"], b["offset"], b["size"]) for b in model.blocks]
        mine = [(b["name"], b["offset"], b["size"]) for b in self.manifest["model"]["parameter_blocks"]]
        if blocks != mine:
            raise ValueError(f"{where}: model/parameter_blocks: differ from the model's")

    def model_vertices(self, model, index: int) -> np.ndarray:
        """(N_U, 3) model.forward of frame index `index`'s parameters."""
        self.check_model(model)
        return model.forward(self.params[index])

    def skin(self, model, index: int) -> np.ndarray:
        """(N_U, 3) the true skin of frame index `index` (the model plus the off-basis residual)."""
        from ..studio.ground_truth import true_skin
        self.check_model(model)
        return true_skin(model, self.params[index], self.residual)[0]


def _array(data, name: str, where: Path, shape: tuple, dtype_kind: str) -> np.ndarray:
    if name not in data.files:
        raise ValueError(f"{where}: {name}: missing")
    a = np.asarray(data[name])
    if a.dtype.kind != dtype_kind or a.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, a.shape)):
        raise ValueError(f"{where}: {name}: expected shape {tuple('*' if s is None else s for s in shape)} "
                         f"of kind {dtype_kind!r}, got {a.shape} {a.dtype}")
    return a


def read_sequence(folder: str | os.PathLike) -> SequenceTruth:
    """The manifest and the ground truth of a finished render (a folder without sequence.json is
    not finished: render it again to complete it)."""
    folder = Path(folder)
    manifest_path = folder / MANIFEST
    if not manifest_path.is_file():
        raise ValueError(f"{folder}: no {MANIFEST}: not a rendered sequence (or its render has not finished)")
    manifest = read_versioned_json(manifest_path, SCHEMA, SEQUENCE_VERSION)
    path = folder / manifest["files"]["ground_truth"]
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as e:
        raise ValueError(f"{path}: cannot read: {e}") from None
    n, c = manifest["frames"], len(manifest["cameras"])
    with data:
        frames = _array(data, "frames", path, (n,), "i")
        params = _array(data, "params", path, (n, None), "f")
        residual = _array(data, "residual", path, (None, 3), "f")
        truth = SequenceTruth(folder, manifest, frames, params, residual)
        for conv in manifest["detections"]["conventions"]:
            truth.keypoints[conv] = _array(data, f"keypoints_{conv}", path, (n, None, 3), "f")
            k = truth.keypoints[conv].shape[1]
            truth.visible[conv] = _array(data, f"visible_{conv}", path, (n, c, k), "b")
            truth.detected[conv] = _array(data, f"detected_{conv}", path, (n, c, k), "b")
    return truth

"""Frame files (data_schema/frame.schema.json) and fit result files (fit_result.schema.json).

A folder of frame files is the "frames" format of io/keypoints3d.py (`is_frame_folder`,
`read_frame_folder`).
"""
from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path
from typing import Any, Callable, Mapping, Optional

import numpy as np

from ..schemas import validate_written
from .atomic_file import write_text
from .text_files import read_versioned_json

UNIT_SCALE = {"metre": 1.0, "centimetre": 0.01, "millimetre": 0.001}
FRAME_VERSION = (1, 0)


def read_frame(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """convention -> (N, 4) x, y, z (metres), confidence; missing points are NaN rows."""
    path = Path(path)
    data = read_versioned_json(path, "frame", FRAME_VERSION)
    scale = UNIT_SCALE[data["units"]]
    out = {}
    for conv, rows in data["keypoints"].items():
        a = np.full((len(rows), 4), np.nan)
        for i, row in enumerate(rows):
            if row is None or any(v is None for v in row):
                continue
            a[i] = row
        a[:, :3] *= scale
        out[conv] = a
    return out


def is_frame_folder(path: Path) -> bool:
    """Claims every folder (the 3D keypoints family tries it last; the reader names what is wrong)."""
    return path.is_dir()


def read_frame_folder(path: str | os.PathLike, frames: Optional[Callable[[list[int]], list[int]]] = None
                      ) -> dict[int, dict[int, dict[str, np.ndarray]]]:
    """frame -> person -> keypoints of every *.json frame file in a folder (ids by `frame_file_ids`).
    Reads every file (`frames` is for readers that read frame by frame)."""
    path = Path(path)
    files = sorted(path.glob("*.json"))
    if not files:
        raise ValueError(f"{path}: no frame files (*.json) in this folder")
    people: dict[int, dict[int, dict[str, np.ndarray]]] = {}
    for f in files:
        frame, person = frame_file_ids(f)
        if person in people.setdefault(frame, {}):
            raise ValueError(f"{path}: two files for frame {frame}, person {person} (the second is {f.name})")
        people[frame][person] = read_frame(f)
    return people


def frame_file_ids(path: Path) -> tuple[int, int]:
    """(frame, person) of a frame file: from a name like 000042_p1.json (what `totalcapture fit`
    writes into triangulated/), else the file's `frame` field and person 0, else the last
    number in the name."""
    m = re.search(r"(\d+)_p(\d+)$", path.stem)
    if m:
        return int(m.group(1)), int(m.group(2))
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        if isinstance(data, dict) and isinstance(data.get("frame"), int):
            return int(data["frame"]), 0
    except (OSError, ValueError):
        pass                                  # read_frame names the problem when it reads the file
    runs = re.findall(r"\d+", path.stem)
    if not runs:
        raise ValueError(f"{path}: no frame number (a 'frame' field or digits in the name)")
    return int(runs[-1]), 0


def _atomic_write_text(path: Path, text: str) -> None:
    write_text(path, text)


def _num(v: float) -> Optional[float]:
    return None if not math.isfinite(v) else float(v)


def write_frame(path: str | os.PathLike, keypoints: Mapping[str, np.ndarray], frame: Optional[int] = None,
                **extra: Any) -> None:
    data: dict[str, Any] = {"format": "totalcapture-frame", "format_version": list(FRAME_VERSION),
                            "units": "metre", **extra}
    if frame is not None:
        data["frame"] = int(frame)
    data["keypoints"] = {conv: [None if not np.isfinite(r).all() else [float(x) for x in r] for r in np.asarray(a)]
                         for conv, a in keypoints.items()}
    validate_written(data, "frame", f"{path} (being written)")
    _atomic_write_text(Path(path), json.dumps(data))


def fit_result_dict(result, model, model_path: str, frame: Optional[str] = None) -> dict[str, Any]:
    data: dict[str, Any] = {
        "format": "totalcapture-fit-result", "format_version": [1, 0], "units": "metre",
        "model": str(model_path),
        "parameters": {b["name"]: [float(v) for v in result.params[model.block(b["name"])]] for b in model.blocks},
        "term_costs": {k: float(v) for k, v in result.term_costs.items()},
        "keypoints": {c: {"fitted": [[float(x) for x in p] for p in result.keypoints[c]],
                          "residual_m": [_num(v) for v in result.residuals_m[c]],
                          "missing": int(result.missing[c])} for c in result.keypoints},
        "iterations": {k: int(v) for k, v in result.iterations.items()},
        "seconds": float(result.seconds),
        "input_changes": [str(w) for w in result.input_changes],
        "warnings": [str(w) for w in result.warnings if w not in result.input_changes],
        "checks": {k: float(v) for k, v in getattr(result, "checks", {}).items() if math.isfinite(v)},
    }
    if frame is not None:
        data["frame"] = frame
    return data


def write_fit_result(path: str | os.PathLike, data: dict[str, Any]) -> None:
    validate_written(data, "fit_result", f"{path} (being written)")
    _atomic_write_text(Path(path), json.dumps(data, indent=1))

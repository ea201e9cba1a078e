"""CMU Panoptic Studio calibration files (calibration_<sequence>.json) -> list[Camera]."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Iterable, Optional

import numpy as np

from ..cameras.camera import Camera, cameras_by_name
from ..schemas import validate
from .text_files import read_json

SCHEMA = "calibration_panoptic"
CENTIMETRE = 0.01


def read_panoptic_calibration(path: str | os.PathLike,
                              types: Optional[Iterable[str]] = None) -> list[Camera]:
    """Cameras of a Panoptic sequence, in file order, optionally only those of the given `types`.

    Assumes the published layout (data_schema/calibration_panoptic.schema.json): K, distCoef
    (OpenCV k1 k2 p1 p2 k3), world-to-camera R and t with t in centimetres (converted to
    metres), resolution [w, h]. Camera names are the file's (e.g. "00_03" for HD panel 0 node 3);
    `type` (vga, hd, kinect-color), `panel` and `node` are kept in `meta`. The world frame is the
    dome's (Panoptic's y axis points down), unchanged.
    """
    path = Path(path)
    data = read_json(path)
    validate(data, SCHEMA, str(path))
    wanted = None if types is None else set(types)
    if wanted is not None:
        present = {c["type"] for c in data["cameras"]}
        unknown = wanted - present
        if unknown:
            raise ValueError(f"{path}: cameras/type: no camera of type {', '.join(sorted(unknown))}; "
                             f"the file has {', '.join(sorted(present))}")
    cameras: list[Camera] = []
    for i, c in enumerate(data["cameras"]):
        if wanted is not None and c["type"] not in wanted:
            continue
        meta = {"type": c["type"]}
        for key in ("panel", "node"):
            if key in c:
                meta[key] = c[key]
        try:
            cameras.append(Camera(name=c["name"], K=c["K"], dist=c["distCoef"], R=c["R"],
                                  t=np.asarray(c["t"], dtype=np.float64).reshape(3) * CENTIMETRE,
                                  size=tuple(c["resolution"]), meta=meta))
        except ValueError as e:
            raise ValueError(f"{path}: cameras/{i}: {e}") from None
    cameras_by_name(cameras, str(path))
    return cameras


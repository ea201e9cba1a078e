"""Read any supported calibration (format found from the content) and our own calibration JSON.

    cameras = read_calibration("config.toml")                 # caliscope, Pose2Sim, Panoptic, OpenCV, ours
    write_calibration_json("cameras.json", cameras)           # data_schema/calibration.schema.json
    cameras = read_calibration_json("cameras.json")

Formats: "totalcapture" (ours), "panoptic" (calibration_<seq>.json), "caliscope" (config.toml),
"pose2sim" (Calib*.toml), "opencv" (intri.yml + extri.yml, or their folder).
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Optional, Sequence

import numpy as np

from ..cameras.camera import Camera, cameras_by_name
from ..schemas import validate, validate_written
from .calibration_opencv import INTRI_FILE, read_opencv_calibration
from .calibration_panoptic import read_panoptic_calibration
from .calibration_toml import read_caliscope_toml, read_pose2sim_toml, toml_calibration_kind
from .frame_file import UNIT_SCALE, _atomic_write_text
from .text_files import read_json, read_text, read_toml

SCHEMA = "calibration"
FORMAT = "totalcapture-calibration"
FORMAT_VERSION = (1, 0)
FORMATS = ("totalcapture", "panoptic", "caliscope", "pose2sim", "opencv")


def detect_calibration_format(path: str | os.PathLike) -> str:
    """One of FORMATS, from the file's content (not its name): YAML header -> opencv, JSON with our
    `format` -> totalcapture, JSON with a `cameras` list -> panoptic, TOML -> by its rotations."""
    path = Path(path)
    if path.is_dir():
        if (path / INTRI_FILE).is_file():
            return "opencv"
        raise ValueError(f"{path}: a folder without {INTRI_FILE}: not a calibration")
    text = read_text(path)
    head = text.lstrip()[:16]
    if head.startswith("%YAML") or head.startswith("---"):
        return "opencv"
    if head.startswith("{"):
        data = read_json(path)
        if isinstance(data, dict) and data.get("format") == FORMAT:
            return "totalcapture"
        if isinstance(data, dict) and isinstance(data.get("cameras"), list):
            return "panoptic"
        raise ValueError(f"{path}: (top level): JSON that is neither a totalcapture calibration "
                         f"(format: {FORMAT!r}) nor a Panoptic one (a cameras list)")
    try:
        data = read_toml(path)
    except ValueError as e:
        raise ValueError(f"{path}: not a known calibration format (expected OpenCV YAML, JSON or TOML; "
                         f"as TOML: {str(e).replace(f'{path}: ', '')})") from None
    try:
        return toml_calibration_kind(data)
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from None


def read_calibration(path: str | os.PathLike, format: Optional[str] = None, **options: Any) -> list[Camera]:
    """Cameras of a calibration file; `format` (one of FORMATS) or found from the content.
    `options` go to the format's reader (e.g. types=["hd"] for Panoptic, include_ignored=True for
    caliscope, image_size=(w, h) for OpenCV)."""
    fmt = format if format is not None else detect_calibration_format(path)
    readers = {"totalcapture": read_calibration_json, "panoptic": read_panoptic_calibration,
               "caliscope": read_caliscope_toml, "pose2sim": read_pose2sim_toml,
               "opencv": read_opencv_calibration}
    if fmt not in readers:
        raise ValueError(f"format: expected one of {', '.join(FORMATS)}, got {fmt!r}")
    return readers[fmt](path, **options)


def read_calibration_json(path: str | os.PathLike) -> list[Camera]:
    """Cameras of our calibration JSON (data_schema/calibration.schema.json), t converted to metres."""
    path = Path(path)
    data = read_json(path)
    validate(data, SCHEMA, str(path))
    if tuple(data["format_version"]) > FORMAT_VERSION or data["format_version"][0] != FORMAT_VERSION[0]:
        raise ValueError(f"{path}: format_version: {data['format_version']} is not readable by this "
                         f"reader ({list(FORMAT_VERSION)})")
    scale = UNIT_SCALE[data["units"]]
    cameras = []
    for i, c in enumerate(data["cameras"]):
        try:
            cameras.append(Camera(name=c["name"], K=c["K"], dist=c["dist"], R=c["R"],
                                  t=np.asarray(c["t"], dtype=np.float64) * scale, size=tuple(c["size"]),
                                  meta=dict(c.get("meta", {}))))
        except ValueError as e:
            raise ValueError(f"{path}: cameras/{i}: {e}") from None
    cameras_by_name(cameras, str(path))
    return cameras


def _json_value(v: Any, where: str) -> Any:
    """Camera meta -> plain JSON values (numpy scalars and arrays included)."""
    if isinstance(v, np.ndarray):
        return _json_value(v.tolist(), where)
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, (list, tuple)):
        return [_json_value(x, where) for x in v]
    if isinstance(v, dict):
        return {str(k): _json_value(x, f"{where}/{k}") for k, x in v.items()}
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    raise ValueError(f"{where}: {type(v).__name__} cannot be written to JSON")


def calibration_dict(cameras: Sequence[Camera], source: Optional[str] = None) -> dict[str, Any]:
    cameras_by_name(cameras)
    data: dict[str, Any] = {"format": FORMAT, "format_version": list(FORMAT_VERSION), "units": "metre"}
    if source is not None:
        data["source"] = str(source)
    data["cameras"] = [{"name": c.name, "size": [int(c.size[0]), int(c.size[1])], "K": c.K.tolist(),
                        "dist": c.dist.tolist(), "R": c.R.tolist(), "t": c.t.tolist(),
                        "meta": _json_value(c.meta, f"camera {c.name!r}: meta")} for c in cameras]
    return data


def write_calibration_json(path: str | os.PathLike, cameras: Sequence[Camera],
                           source: Optional[str] = None) -> None:
    """Write cameras as our calibration JSON (full float precision, so they read back exactly)."""
    data = calibration_dict(cameras, source)
    validate_written(data, SCHEMA, f"{path} (being written)")
    _atomic_write_text(Path(path), json.dumps(data, indent=1))

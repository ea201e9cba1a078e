"""TOML calibrations -> list[Camera]: caliscope's config.toml and Pose2Sim's Calib*.toml.

Both are one table per camera with `size`, `matrix`, `distortions`, `rotation`, `translation`;
they differ in the rotation (caliscope: 3x3 matrix, Pose2Sim: Rodrigues vector) and in what else
the tables hold. `toml_calibration_kind` tells them apart by that rotation.
"""
from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from ..cameras.camera import Camera, cameras_by_name
from ..schemas import validate
from .text_files import read_toml

CALISCOPE_SCHEMA = "calibration_caliscope"
POSE2SIM_SCHEMA = "calibration_pose2sim"
_CALISCOPE_CAMERA = re.compile(r"^cam_([0-9]+)$")
POSE2SIM_NON_CAMERA_TABLES = ("metadata",)


def toml_calibration_kind(data: dict[str, Any]) -> str:
    """'caliscope' or 'pose2sim' for a parsed TOML calibration, from the shape of its rotations."""
    shapes = set()
    for table in data.values():
        if isinstance(table, dict) and "matrix" in table and "rotation" in table:
            try:
                shapes.add(np.asarray(table["rotation"], dtype=np.float64).shape)
            except (TypeError, ValueError):
                continue
    if shapes == {(3, 3)}:
        return "caliscope"
    if shapes == {(3,)}:
        return "pose2sim"
    raise ValueError("not a caliscope (3x3 rotation) or Pose2Sim (Rodrigues rotation) calibration: "
                     f"camera tables with rotation shapes {sorted(shapes) or 'none'}")


def _size(value: list, where: str) -> tuple[int, int]:
    w, h = value
    if w != int(w) or h != int(h):
        raise ValueError(f"{where}: size: expected whole pixel counts, got {value}")
    return int(w), int(h)


def read_caliscope_toml(path: str | os.PathLike, include_ignored: bool = False) -> list[Camera]:
    """Cameras of a caliscope config.toml, ordered by port.

    Assumes caliscope's layout (data_schema/calibration_caliscope.schema.json): tables
    [cam_<port>] with size [w, h], matrix (K), distortions (OpenCV order), rotation (3x3) and
    translation (metres), both world to camera. Camera names are the table names, "cam_<port>",
    which is how caliscope's point files (column `port`) refer to them. Cameras with
    `ignore = true` are left out unless `include_ignored` (they may have no extrinsics). `port`,
    `error` (calibration RMSE, px), `ignore` and `rotation_count` are kept in `meta`;
    rotation_count is informational: caliscope un-rotates its detections back to the sensor's
    orientation, the one the calibration describes.
    """
    path = Path(path)
    data = read_toml(path)
    validate(data, CALISCOPE_SCHEMA, str(path))
    tables = sorted((int(m.group(1)), key) for key in data if (m := _CALISCOPE_CAMERA.match(key)))
    if not tables:
        raise ValueError(f"{path}: (top level): no [cam_<port>] tables: not a caliscope config.toml")
    cameras: list[Camera] = []
    for number, key in tables:
        t = data[key]
        where = f"{path}: {key}"
        if "port" in t and t["port"] != number:
            raise ValueError(f"{where}: port: {t['port']} does not match the table name {key!r}")
        if t.get("ignore", False) and not include_ignored:
            continue
        meta = {k: t[k] for k in ("port", "error", "ignore", "rotation_count") if k in t}
        try:
            cameras.append(Camera(name=key, K=t["matrix"], dist=t["distortions"], R=t["rotation"],
                                  t=np.asarray(t["translation"], dtype=np.float64).reshape(3),
                                  size=_size(t["size"], where), meta=meta))
        except KeyError as e:  # an ignored camera without extrinsics, asked for
            raise ValueError(f"{where}: {e.args[0]}: missing (camera not calibrated)") from None
        except ValueError as e:
            raise ValueError(f"{where}: {e}") from None
    if not cameras:
        raise ValueError(f"{path}: every camera has ignore = true")
    return cameras


def read_pose2sim_toml(path: str | os.PathLike) -> list[Camera]:
    """Cameras of a Pose2Sim calibration TOML, in file order.

    Assumes Pose2Sim's layout (data_schema/calibration_pose2sim.schema.json): one table per camera
    with size [w, h], matrix (K), distortions (k1 k2 p1 p2), rotation as a Rodrigues vector and
    translation in metres, both world to camera; every table but [metadata] is a camera. Camera
    names are the tables' `name` (else the table name, which is kept in meta["table"]). Tables
    with fisheye = true are refused: Camera holds the standard OpenCV model, not cv2.fisheye.
    """
    path = Path(path)
    data = read_toml(path)
    validate(data, POSE2SIM_SCHEMA, str(path))
    cameras: list[Camera] = []
    for key, t in data.items():
        if key in POSE2SIM_NON_CAMERA_TABLES:
            continue
        where = f"{path}: {key}"
        if t.get("fisheye", False):
            raise ValueError(f"{where}: fisheye: true is not supported (the OpenCV fisheye model); "
                             "recalibrate with the standard model or undistort the detections first")
        R, _ = cv2.Rodrigues(np.asarray(t["rotation"], dtype=np.float64))
        try:
            cameras.append(Camera(name=t.get("name", key), K=t["matrix"], dist=t["distortions"], R=R,
                                  t=t["translation"], size=_size(t["size"], where),
                                  meta={"table": key, "fisheye": False}))
        except ValueError as e:
            raise ValueError(f"{where}: {e}") from None
    if not cameras:
        raise ValueError(f"{path}: (top level): no camera tables")
    cameras_by_name(cameras, str(path))
    return cameras

"""Studio description files (data_schema/studio.schema.json): the cameras of a synthetic studio,
with the depth-sensor noise model and scene options it was rendered with."""
from __future__ import annotations

import json
import math
import os
import tempfile
from dataclasses import asdict, fields
from pathlib import Path
from typing import Optional

import numpy as np

from ..cameras.camera import Camera
from ..schemas import validate
from .text_files import read_versioned_json
from ..studio.rig import StudioRig
from ..studio.scene import SceneOptions
from ..studio.sensor_noise import DepthNoise

STUDIO_VERSION = (1, 0)


def _camera_json(camera: Camera, kind: str) -> dict:
    return {"name": camera.name, "kind": kind, "size": list(camera.size), "K": camera.K.tolist(),
            "dist": camera.dist.tolist(), "R": camera.R.tolist(), "t": camera.t.tolist()}


def _plain(options) -> dict:
    """A frozen options dataclass as JSON values (tuples -> lists, inf -> null)."""
    out = {}
    for k, v in asdict(options).items():
        if isinstance(v, tuple):
            v = list(v)
        if isinstance(v, float) and math.isinf(v):
            v = None
        out[k] = v
    return out


def write_studio(path: str | os.PathLike, rig: StudioRig, noise: Optional[DepthNoise] = None,
                 scene: Optional[SceneOptions] = None) -> None:
    """Write atomically; the result is validated against the schema before it replaces `path`."""
    path = Path(path)
    data: dict = {"format": "totalcapture-studio", "format_version": list(STUDIO_VERSION), "units": "metre",
                  "target": np.asarray(rig.target, dtype=float).tolist(),
                  "cameras": [_camera_json(c, "colour") for c in rig.colour] + [_camera_json(c, "depth") for c in rig.depth]}
    if "layout" in rig.meta:
        data["layout"] = rig.meta["layout"]
    if "options" in rig.meta:
        data["layout_options"] = rig.meta["options"]
    if noise is not None:
        data["depth_noise"] = _plain(noise)
    if scene is not None:
        data["scene"] = _plain(scene)
    validate(data, "studio", str(path))
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump(data, f, indent=1)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _options(cls, values: dict):
    kw = {}
    names = {f.name for f in fields(cls)}
    for k, v in values.items():
        if k in names:
            kw[k] = tuple(v) if isinstance(v, list) else (math.inf if v is None else v)
    return cls(**kw)


def read_studio(path: str | os.PathLike) -> tuple[StudioRig, Optional[DepthNoise], Optional[SceneOptions]]:
    """(rig, depth noise or None, scene options or None). Malformed files raise ValueError
    naming the file and the field."""
    path = Path(path)
    data = read_versioned_json(path, "studio", STUDIO_VERSION)
    colour, depth = [], []
    for i, c in enumerate(data["cameras"]):
        try:
            cam = Camera(c["name"], c["K"], c["dist"], c["R"], c["t"], tuple(c["size"]), {"kind": c["kind"]})
        except ValueError as e:
            raise ValueError(f"{path}: cameras/{i}: {e}") from None
        (colour if c["kind"] == "colour" else depth).append(cam)
    names = [c["name"] for c in data["cameras"]]
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise ValueError(f"{path}: cameras: name {dup!r} is used twice")
    rig = StudioRig(colour, depth, np.asarray(data.get("target", [0.0, 0.0, 0.0]), dtype=float),
                    {"layout": data.get("layout", ""), "options": data.get("layout_options", {})})
    noise = _options(DepthNoise, data["depth_noise"]) if "depth_noise" in data else None
    scene = _options(SceneOptions, data["scene"]) if "scene" in data else None
    return rig, noise, scene

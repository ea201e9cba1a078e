"""TRC marker files (OpenSim's tab-separated text): read, write, and turn into keypoints.

    trc = read_trc("trial.trc")                        # TrcData, positions in metres
    frames = pose2sim_trc_keypoints(trc)               # {frame: {0: {"body25b": (25, 4)}}}, our axes
    write_trc("out.trc", trc)

Registered as the "trc" format of io/keypoints3d.py (`is_trc_file`, `read_pose2sim_trc`).

Layout (OpenSim "Marker (.trc) Files"): line 1 `PathFileType 4 (X/Y/Z) <file>`; line 2 header
keys (DataRate CameraRate NumFrames NumMarkers Units OrigDataRate OrigDataStartFrame
OrigNumFrames); line 3 their values; line 4 `Frame#`, `Time`, then each marker name followed by
two empty fields; line 5 `X1 Y1 Z1 X2 ...`; then one line per frame. An empty field is a missing
coordinate (a marker is missing when any of its three is).
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional, Sequence

import numpy as np

from .frame_file import _atomic_write_text
from .input_warnings import warn_input
from .keypoint_mapping import load_keypoint_mapping
from ..schemas import validate
from .text_files import read_text

HEADER_KEYS = ("DataRate", "CameraRate", "NumFrames", "NumMarkers", "Units", "OrigDataRate",
               "OrigDataStartFrame", "OrigNumFrames")
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
# Pose2Sim writes TRC files Y-up for OpenSim: its (X, Y, Z) are the calibration world's (Y, Z, X)
# (Pose2Sim's zup2yup). World = TRC[:, [2, 0, 1]] puts them back in the cameras' (Z-up) frame;
# checked by projecting the shared demo's TRC into its cameras (~11 px median against OpenPose).
POSE2SIM_TRC_TO_WORLD = (2, 0, 1)


@dataclass
class TrcData:
    markers: list[str]
    positions: np.ndarray                  # (F, M, 3) metres, NaN = missing
    rate: float                            # frames per second (DataRate)
    frames: Optional[np.ndarray] = None    # (F,) Frame# column; default 1..F
    times: Optional[np.ndarray] = None     # (F,) seconds; default frames / rate (as Pose2Sim writes)
    header: dict[str, str] = field(default_factory=dict)   # line 2/3 as read (for messages, round trips)

    def __post_init__(self) -> None:
        self.positions = np.asarray(self.positions, dtype=np.float64)
        F = self.positions.shape[0] if self.positions.ndim == 3 else -1
        if self.positions.ndim != 3 or self.positions.shape[1:] != (len(self.markers), 3):
            raise ValueError(f"TrcData: positions: expected (frames, {len(self.markers)}, 3), "
                             f"got {self.positions.shape}")
        if len(set(self.markers)) != len(self.markers) or not all(self.markers):
            raise ValueError("TrcData: markers: names must be non-empty and distinct")
        if not (math.isfinite(self.rate) and self.rate > 0):
            raise ValueError(f"TrcData: rate: expected a positive frame rate, got {self.rate}")
        self.frames = (np.arange(1, F + 1) if self.frames is None
                       else np.asarray(self.frames, dtype=np.int64).reshape(-1))
        self.times = (self.frames / self.rate if self.times is None
                      else np.asarray(self.times, dtype=np.float64).reshape(-1))
        if self.frames.shape != (F,) or self.times.shape != (F,):
            raise ValueError(f"TrcData: frames/times: expected {F} values each")


def _fields(line: str) -> list[str]:
    return [v.strip() for v in line.rstrip("\r\n").split("\t")]


def _number(text: str, where: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"{where}: expected a number, got {text!r}") from None


def read_trc(path: str | os.PathLike) -> TrcData:
    """A TRC file; coordinates converted from its Units (m, cm, mm) to metres, axes as written."""
    path = Path(path)
    lines = read_text(path).splitlines()
    if len(lines) < 5:
        raise ValueError(f"{path}: {len(lines)} lines: a TRC file has 5 header lines")
    if _fields(lines[0])[0] != "PathFileType":
        raise ValueError(f"{path}: line 1: expected 'PathFileType', got {lines[0][:40]!r}")
    keys, values = _fields(lines[1]), _fields(lines[2])
    header = dict(zip(keys, values))
    validate(header, "trc_header", f"{path}: header (lines 2-3)")   # data_schema/trc_header.schema.json
    units = header["Units"]
    rate = _number(header["DataRate"], f"{path}: DataRate")
    num_frames = _number(header["NumFrames"], f"{path}: NumFrames")
    num_markers = _number(header["NumMarkers"], f"{path}: NumMarkers")
    names_line = _fields(lines[3])
    if names_line[:2] != ["Frame#", "Time"]:
        raise ValueError(f"{path}: line 4: expected 'Frame#' and 'Time' first, got {names_line[:2]}")
    markers = [n for n in names_line[2:] if n]
    if len(markers) != num_markers:
        raise ValueError(f"{path}: NumMarkers: {num_markers:g}, but line 4 names {len(markers)} markers")
    width = 2 + 3 * len(markers)
    rows, short = [], []
    for k, line in enumerate(lines[5:], start=6):
        if not line.strip():
            continue
        f = _fields(line)
        if len(f) > width and any(f[width:]):
            raise ValueError(f"{path}: line {k}: {len(f)} fields, expected {width} (Frame#, Time, 3 x "
                             f"{len(markers)} markers)")
        if len(f) < width:
            short.append((k, len(f)))
        f = (f + [""] * width)[:width]   # a cut-off row's last markers read as missing (and named below)
        if not f[0] or not f[1]:
            raise ValueError(f"{path}: line {k}: Frame# and Time are required")
        rows.append([_number(v, f"{path}: line {k}: column {j + 1}") if v else np.nan
                     for j, v in enumerate(f)])
    if len(rows) != num_frames:
        raise ValueError(f"{path}: NumFrames: {num_frames:g}, but the file has {len(rows)} frame lines")
    if short:
        k, n = short[0]
        first = markers[max(0, n - 2) // 3] if n >= 2 else "Frame#"
        warn_input(f"{path}: {len(short)} frame line{'s' if len(short) > 1 else ''} shorter than the header's "
                   f"{width} fields (first: line {k}, {n} fields): their markers from {first} on read as missing")
    data = np.array(rows, dtype=np.float64).reshape(len(rows), width)
    if (data[:, 0] != np.round(data[:, 0])).any():
        raise ValueError(f"{path}: Frame#: expected whole numbers")
    positions = data[:, 2:].reshape(len(rows), len(markers), 3) * UNITS[units]
    positions[~np.isfinite(positions).all(axis=2)] = np.nan
    try:
        return TrcData(markers=markers, positions=positions, rate=rate, frames=data[:, 0].astype(np.int64),
                       times=data[:, 1], header=header)
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from None


def _format(v: float) -> str:
    return "" if not math.isfinite(v) else repr(float(v))


def write_trc(path: str | os.PathLike, trc: TrcData, units: str = "m") -> None:
    """Write a TRC file (coordinates in `units`: m, cm or mm); missing markers as empty fields."""
    path = Path(path)
    if units not in UNITS:
        raise ValueError(f"units: expected one of {', '.join(UNITS)}, got {units!r}")
    F, M = trc.positions.shape[:2]
    start = int(trc.frames[0]) if F else 1
    values = {"DataRate": f"{trc.rate:g}", "CameraRate": f"{trc.rate:g}", "NumFrames": str(F),
              "NumMarkers": str(M), "Units": units, "OrigDataRate": f"{trc.rate:g}",
              "OrigDataStartFrame": str(start), "OrigNumFrames": str(F)}
    for key in ("CameraRate", "OrigDataRate", "OrigDataStartFrame", "OrigNumFrames"):
        values[key] = trc.header.get(key, values[key])   # what the source said, kept on a round trip
    out = ["\t".join(("PathFileType", "4", "(X/Y/Z)", path.name)),
           "\t".join(HEADER_KEYS), "\t".join(values[k] for k in HEADER_KEYS),
           "\t".join(["Frame#", "Time"] + [f"{m}\t\t" for m in trc.markers]).rstrip("\t"),
           "\t".join(["", ""] + [f"{a}{i + 1}" for i in range(M) for a in "XYZ"])]
    scaled = trc.positions / UNITS[units]
    for k in range(F):
        out.append("\t".join([str(int(trc.frames[k])), repr(float(trc.times[k]))]
                             + [_format(v) for v in scaled[k].reshape(-1)]))
    _atomic_write_text(path, "\n".join(out) + "\n")


def trc_keypoints(trc: TrcData, mapping: str, axes: Sequence[int] = (0, 1, 2),
                  first_frame: Optional[int] = None) -> dict[int, dict[int, dict[str, np.ndarray]]]:
    """Markers -> {frame: {0: {convention: (N, 4)}}} through a mapping table (by marker name),
    confidence 1 for present markers; a TRC holds one subject, given person id 0.

    `axes`: world coordinate i is the file's axes[i]. `first_frame`: the frame number of the
    file's first Frame# (None keeps Frame# as the frame number). Markers the table does not list
    are an error (they would be silently lost); table points without a marker stay NaN.
    """
    table = load_keypoint_mapping(mapping)
    axes = list(axes)
    if sorted(axes) != [0, 1, 2]:
        raise ValueError(f"axes: expected a permutation of 0, 1, 2, got {axes}")
    targets = [table.target_index_of_name(m) for m in trc.markers]
    offset = 0 if first_frame is None or not len(trc.frames) else first_frame - int(trc.frames[0])
    out: dict[int, dict[int, dict[str, np.ndarray]]] = {}
    for k, frame in enumerate(trc.frames):
        a = np.full((table.target_size, 4), np.nan)
        for m, t in enumerate(targets):
            p = trc.positions[k, m]
            if t is not None and np.isfinite(p).all():
                a[t, :3], a[t, 3] = p[axes], 1.0
        out[int(frame) + offset] = {0: {table.target: a}}
    return out


def pose2sim_trc_keypoints(trc: TrcData, first_frame: int = 0,
                           mapping: str = "pose2sim_body25b_trc") -> dict[int, dict[int, dict[str, np.ndarray]]]:
    """A Pose2Sim TRC as our keypoints: markers mapped by data_schema/mappings/<mapping>.json,
    axes back to the calibration's world (POSE2SIM_TRC_TO_WORLD) and frames numbered from
    `first_frame` (the first image of the triangulated range, e.g. 0 for '..._0-100.trc', which
    Pose2Sim writes as Frame# 1), so they line up with the detection files' frame numbers."""
    return trc_keypoints(trc, mapping, axes=POSE2SIM_TRC_TO_WORLD, first_frame=first_frame)


def is_trc_file(path: Path) -> bool:
    """A .trc file (the 3D keypoints family's test)."""
    return path.is_file() and path.suffix.lower() == ".trc"


def read_pose2sim_trc(path: str | os.PathLike, frames: Optional[Callable[[list[int]], list[int]]] = None,
                      first_frame: int = 0) -> dict[int, dict[int, dict[str, np.ndarray]]]:
    """The 3D keypoints family's reader: `pose2sim_trc_keypoints` of the file. Reads every frame
    (`frames` is for readers that read frame by frame)."""
    return pose2sim_trc_keypoints(read_trc(path), first_frame=first_frame)

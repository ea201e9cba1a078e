"""caliscope's MediaPipe Holistic point files: xy_HOLISTIC.csv -> DetectionSequence and
xyz_HOLISTIC.csv -> per-frame 3D keypoints.

caliscope (github mprib/caliscope, trackers/holistic/holistic_tracker.py) numbers the points of
one Holistic result as point_id = block offset + landmark index:
    0..32     pose             -> mediapipe33
    100..120  right hand       -> hand21_right (RIGHT_HAND_OFFSET = 100; MediaPipe hand order = ours)
    200..220  left hand        -> hand21_left  (LEFT_HAND_OFFSET = 200)
    500..     face mesh        -> FACE_MESH ("mediapipe_face_mesh", 478 rows: MediaPipe's 468
                                  face-mesh points + 10 iris points, indexed by face-mesh index)
The hands are the subject's (Holistic attaches them to the pose's wrists): in the shared 4-camera
recording the 3D point 100 lies 3.5 cm from pose 16 (right wrist) and 12 cm from pose 15.
We have no face-mesh convention: the face-mesh entry is kept so that callers can use the few
points caliscope tracks; `face_mesh=False` drops it. The CSV has no confidences: present points
get 1.0, absent ones are NaN rows. Pixels are caliscope's (whole pixels, already un-rotated to
the sensor's orientation, which is the one the calibration describes).

Registered as the "holistic_csv" format of io/detections.py (`read_holistic_detections`) and of
io/keypoints3d.py (`read_holistic_keypoints3d`), both claimed by `is_holistic_csv`.
"""
from __future__ import annotations

import csv
import os
from pathlib import Path
from typing import Callable, Optional, Sequence

import numpy as np

from ..schemas import validate

from ..cameras.detections import DetectionSequence, Person2D
from .keypoint_mapping import convention_size

FACE_MESH = "mediapipe_face_mesh"
FACE_MESH_POINTS = 478
# (first point_id, convention); block sizes come from the convention tables.
BLOCKS: tuple[tuple[int, str], ...] = ((0, "mediapipe33"), (100, "hand21_right"), (200, "hand21_left"),
                                      (500, FACE_MESH))
XY_COLUMNS = ("sync_index", "port", "point_id", "img_loc_x", "img_loc_y")
XYZ_COLUMNS = ("sync_index", "point_id", "x_coord", "y_coord", "z_coord")


def camera_name(port: int) -> str:
    """caliscope's name for the camera on `port` (its config.toml table name)."""
    return f"cam_{port}"


def _block_sizes() -> list[int]:
    return [FACE_MESH_POINTS if conv == FACE_MESH else convention_size(conv) for _, conv in BLOCKS]


def _columns(path: Path, names: Sequence[str], schema: str) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """(file line of each data row, the named columns as float arrays); errors name line and column."""
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
    except OSError as e:
        raise ValueError(f"{path}: cannot read: {e.strerror or e}") from None
    except (UnicodeDecodeError, csv.Error) as e:
        raise ValueError(f"{path}: not a CSV text file: {e}") from None
    if not rows:
        raise ValueError(f"{path}: empty file (expected a header with {', '.join(names)})")
    header = [h.strip() for h in rows[0]]
    missing = [n for n in names if n not in header]
    if missing:
        raise ValueError(f"{path}: header: no column {', '.join(missing)} (expected {', '.join(names)})")
    validate(header, schema, f"{path}: header")   # data_schema/<schema>.schema.json documents the format
    lines = [i + 2 for i, r in enumerate(rows[1:]) if r]   # file line of each data row (blank lines skipped)
    body = [r for r in rows[1:] if r]
    if min(map(len, body), default=len(header)) < len(header):
        short = next(i for i, r in enumerate(body) if len(r) < len(header))
        raise ValueError(f"{path}: line {lines[short]}: {len(body[short])} fields, expected {len(header)}")
    columns = list(zip(*body))
    out = {}
    for name in names:
        values = columns[header.index(name)] if body else ()
        try:
            out[name] = np.array(values, dtype=np.float64)
        except ValueError:
            bad = next(i for i, v in enumerate(values) if not _is_number(v))
            raise ValueError(f"{path}: line {lines[bad]}: {name}: expected a number, got {values[bad]!r}") from None
        bad = np.flatnonzero(~np.isfinite(out[name]))
        if bad.size:
            raise ValueError(f"{path}: line {lines[bad[0]]}: {name}: expected a finite number, "
                             f"got {values[bad[0]]!r}")
    return np.array(lines, dtype=np.int64), out


def _is_number(v: str) -> bool:
    try:
        float(v)
        return True
    except ValueError:
        return False


def _integers(path: Path, lines: np.ndarray, cols: dict[str, np.ndarray],
              names: Sequence[str]) -> dict[str, np.ndarray]:
    out = {}
    for name in names:
        a = cols[name]
        bad = np.flatnonzero((a != np.round(a)) | (a < 0))
        if bad.size:
            raise ValueError(f"{path}: line {lines[bad[0]]}: {name}: expected a whole number >= 0, got {a[bad[0]]:g}")
        out[name] = a.astype(np.int64)
    return out


def _split_point_ids(path: Path, lines: np.ndarray, point_id: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """point_id -> (block index, row in the block); unknown ids are errors naming the line."""
    sizes = _block_sizes()
    block = np.full(point_id.shape, -1)
    row = np.zeros_like(point_id)
    for b, ((start, _), size) in enumerate(zip(BLOCKS, sizes)):
        inside = (point_id >= start) & (point_id < start + size)
        block[inside], row[inside] = b, point_id[inside] - start
    bad = np.flatnonzero(block < 0)
    if bad.size:
        ranges = ", ".join(f"{s}-{s + n - 1} {conv}" for (s, conv), n in zip(BLOCKS, sizes))
        raise ValueError(f"{path}: line {lines[bad[0]]}: point_id: {point_id[bad[0]]} is not a Holistic "
                         f"point id ({ranges})")
    return block, row


def _check_unique(path: Path, lines: np.ndarray, keys: np.ndarray, what: str) -> None:
    _, first, counts = np.unique(keys, axis=0, return_index=True, return_counts=True)
    if (counts > 1).any():
        dup = np.flatnonzero((keys == keys[first[np.argmax(counts > 1)]]).all(axis=1))
        raise ValueError(f"{path}: lines {lines[dup[0]]} and {lines[dup[1]]}: the same {what} twice")


def _group(keys: np.ndarray) -> list[np.ndarray]:
    """Row indices grouped by equal key rows (keys sorted lexicographically)."""
    order = np.lexsort(keys.T[::-1])
    k = keys[order]
    starts = np.flatnonzero(np.r_[True, (k[1:] != k[:-1]).any(axis=1)])
    return np.split(order, starts[1:])


def _assemble(block: np.ndarray, row: np.ndarray, values: np.ndarray, face_mesh: bool) -> dict[str, np.ndarray]:
    """One frame (and camera): rows -> convention arrays, values (n, d) plus confidence 1."""
    sizes = _block_sizes()
    out = {}
    for b in np.unique(block):
        conv = BLOCKS[b][1]
        if conv == FACE_MESH and not face_mesh:
            continue
        a = np.full((sizes[b], values.shape[1] + 1), np.nan)
        m = block == b
        a[row[m], :-1] = values[m]
        a[row[m], -1] = 1.0
        out[conv] = a
    return out


def is_holistic_csv(path: Path) -> bool:
    """A .csv file (the families' test: the readers check the columns)."""
    return path.is_file() and path.suffix.lower() == ".csv"


def read_holistic_xy_csv(path: str | os.PathLike, cameras: Optional[Sequence[str]] = None,
                         face_mesh: bool = True) -> DetectionSequence:
    """caliscope's xy_<TRACKER>.csv (Holistic point ids): one person per camera per frame.

    Frame = sync_index, camera = "cam_<port>" (caliscope's config.toml names); if `cameras` (the
    calibration's names) is given, a port without a camera there is an error. Uses the columns
    sync_index, port, point_id, img_loc_x, img_loc_y; the others (frame_index, frame_time,
    obj_loc_*) are not read. See the module doc for the point ids.
    """
    path = Path(path)
    lines, cols = _columns(path, XY_COLUMNS, "holistic_xy_csv")
    if lines.size == 0:
        raise ValueError(f"{path}: no data rows")
    ints = _integers(path, lines, cols, ("sync_index", "port", "point_id"))
    block, row = _split_point_ids(path, lines, ints["point_id"])
    keys = np.stack([ints["sync_index"], ints["port"], ints["point_id"]], axis=1)
    _check_unique(path, lines, keys, "(sync_index, port, point_id)")
    ports = sorted(set(ints["port"].tolist()))
    names = {p: camera_name(p) for p in ports}
    if cameras is not None:
        unknown = [names[p] for p in ports if names[p] not in cameras]
        if unknown:
            raise ValueError(f"{path}: port: {', '.join(unknown)} not among the calibration's cameras "
                             f"({', '.join(cameras)})")
    xy = np.stack([cols["img_loc_x"], cols["img_loc_y"]], axis=1)
    frames: dict[int, dict[str, list[Person2D]]] = {}
    for idx in _group(keys[:, :2]):
        f, port = int(keys[idx[0], 0]), int(keys[idx[0], 1])
        kp = _assemble(block[idx], row[idx], xy[idx], face_mesh)
        if kp:
            frames.setdefault(f, {})[names[port]] = [Person2D(keypoints=kp)]
    order = list(cameras) if cameras is not None else [names[p] for p in ports]
    return DetectionSequence(cameras=[c for c in order if c in names.values()], frames=frames, source=str(path))


def read_holistic_xyz_csv(path: str | os.PathLike, face_mesh: bool = True) -> dict[int, dict[str, np.ndarray]]:
    """caliscope's xyz_<TRACKER>.csv (its own triangulation, metres, calibration world frame):
    sync_index -> {convention: (N, 4) x, y, z, confidence 1; NaN rows missing}."""
    path = Path(path)
    lines, cols = _columns(path, XYZ_COLUMNS, "holistic_xyz_csv")
    if lines.size == 0:
        raise ValueError(f"{path}: no data rows")
    ints = _integers(path, lines, cols, ("sync_index", "point_id"))
    block, row = _split_point_ids(path, lines, ints["point_id"])
    keys = np.stack([ints["sync_index"], ints["point_id"]], axis=1)
    _check_unique(path, lines, keys, "(sync_index, point_id)")
    xyz = np.stack([cols["x_coord"], cols["y_coord"], cols["z_coord"]], axis=1)
    out: dict[int, dict[str, np.ndarray]] = {}
    for idx in _group(keys[:, :1]):
        kp = _assemble(block[idx], row[idx], xyz[idx], face_mesh)
        if kp:
            out[int(keys[idx[0], 0])] = kp
    return out


def read_holistic_detections(path: str | os.PathLike, cameras: Optional[Sequence[str]] = None,
                             layout: Optional[str] = None, face_mesh: bool = True) -> DetectionSequence:
    """The detections family's reader: `read_holistic_xy_csv`. `layout` names an OpenPose body
    layout; Holistic's points are numbered by caliscope (the module doc), so it does not apply."""
    return read_holistic_xy_csv(path, cameras=cameras, face_mesh=face_mesh)


def read_holistic_keypoints3d(path: str | os.PathLike,
                              frames: Optional[Callable[[list[int]], list[int]]] = None
                              ) -> dict[int, dict[int, dict[str, np.ndarray]]]:
    """The 3D keypoints family's reader: one person (0) per sync_index, without the face mesh
    (no convention of ours). Reads every frame (`frames` is for readers that read frame by frame)."""
    return {f: {0: kp} for f, kp in read_holistic_xyz_csv(path, face_mesh=False).items()}

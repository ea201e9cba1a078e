"""OpenPose JSON detections (one file per image, one folder per camera) -> DetectionSequence.

    seq = read_openpose_sequence("pose/", layout="BODY_25B", cameras=[c.name for c in cameras])
    write_openpose_json(openpose_file_path("pose/", "cam01", 7), people, layout="BODY_25")

Registered as the "openpose" format of io/detections.py (`is_openpose_folder`, this reader).

The body layout is the caller's to name when the array length cannot tell it: 25 points are
BODY_25 or BODY_25B, which differ in order. 18 points are OpenPose's COCO model, mapped by name
onto our coco19 through data_schema/mappings/openpose_coco18.json (body_centre stays missing).
"""
from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Mapping, Optional, Sequence

import numpy as np

from ..cameras.detections import DetectionSequence, Person2D
from ..schemas import validate, validate_written
from .atomic_file import write_text
from .keypoint_mapping import convention_size, load_keypoint_mapping
from .text_files import read_json

SCHEMA = "openpose_keypoints"
# OpenPose --model_pose name -> (our convention, mapping table or None when the order is ours).
BODY_LAYOUTS: dict[str, tuple[str, Optional[str]]] = {
    "BODY_25": ("body25", None),
    "BODY_25B": ("body25b", None),
    "COCO": ("coco19", "openpose_coco18"),
}
LAYOUT_ALIASES = {"COCO18": "COCO", "COCO_18": "COCO", "BODY25": "BODY_25", "BODY25B": "BODY_25B"}
# The other OpenPose arrays: field -> our convention (hands and face use OpenPose's order).
PART_FIELDS = {"hand_left_keypoints_2d": "hand21_left", "hand_right_keypoints_2d": "hand21_right",
               "face_keypoints_2d": "face70"}
FOLDER_SUFFIX = "_json"   # OpenPose/Pose2Sim name camera folders <camera>_json
_DIGITS = re.compile(r"[0-9]+")


def normalise_layout(layout: str) -> str:
    key = layout.strip().upper()
    key = LAYOUT_ALIASES.get(key, key)
    if key not in BODY_LAYOUTS:
        raise ValueError(f"layout: expected one of {', '.join(BODY_LAYOUTS)} (or COCO18), got {layout!r}")
    return key


def _body_points(layout: str) -> int:
    conv, mapping = BODY_LAYOUTS[layout]
    return load_keypoint_mapping(mapping).source_size if mapping else convention_size(conv)


def infer_layout(num_points: int, where: str) -> str:
    """The body layout from the number of points, when only one layout has that many."""
    matches = [name for name in BODY_LAYOUTS if _body_points(name) == num_points]
    if len(matches) == 1:
        return matches[0]
    if len(matches) > 1:
        raise ValueError(f"{where}: {num_points} body points fit {' and '.join(matches)}, which differ in "
                         f"order: say which with `layout` (layout={matches[0]!r} or {matches[1]!r}; "
                         "Pose2Sim's demo data is BODY_25B)")
    sizes = ", ".join(f"{name} {_body_points(name)}" for name in BODY_LAYOUTS)
    raise ValueError(f"{where}: {num_points} body points is no supported layout ({sizes})")


def _triplets(values: list, points: int, where: str, what: str) -> np.ndarray:
    """Flattened x, y, c -> (points, 3); (0, 0, 0) and confidence <= 0 become NaN rows."""
    if len(values) != 3 * points:
        raise ValueError(f"{where}: expected {3 * points} numbers ({points} x 3, {what}), got {len(values)}")
    a = np.asarray(values, dtype=np.float64).reshape(points, 3)
    missing = ~np.isfinite(a).all(axis=1) | (a[:, 2] <= 0) | (a == 0).all(axis=1)
    a[missing] = np.nan
    return a


def _person_id(value) -> Optional[int]:
    if isinstance(value, list):
        value = value[0] if value else -1
    return None if value < 0 else int(value)


def read_openpose_json(path: str | os.PathLike, layout: Optional[str] = None) -> list[Person2D]:
    """The people of one OpenPose JSON file. The body layout as named (see the module doc), or
    inferred from the array length where only one layout fits. Undetected points ((0, 0, 0) or
    confidence 0) are NaN rows; an empty or wholly undetected array leaves its convention out, and
    a person with no detected point at all is left out. person_id -1 (no tracking) is id None."""
    path = Path(path)
    data = read_json(path)
    validate(data, SCHEMA, str(path))
    fixed = normalise_layout(layout) if layout is not None else None
    people = []
    for i, p in enumerate(data["people"]):
        where = f"{path}: people[{i}]"
        keypoints: dict[str, np.ndarray] = {}
        body = p["pose_keypoints_2d"]
        if body:
            if fixed is None and len(body) % 3:
                raise ValueError(f"{where}.pose_keypoints_2d: expected x, y, confidence triplets, "
                                 f"got {len(body)} numbers")
            name = fixed or infer_layout(len(body) // 3, f"{where}.pose_keypoints_2d")
            conv, mapping = BODY_LAYOUTS[name]
            a = _triplets(body, _body_points(name), f"{where}.pose_keypoints_2d", name)
            keypoints[conv] = load_keypoint_mapping(mapping).map_array(a) if mapping else a
        for field, conv in PART_FIELDS.items():
            values = p.get(field, [])
            if values:
                keypoints[conv] = _triplets(values, convention_size(conv), f"{where}.{field}", conv)
        keypoints = {c: a for c, a in keypoints.items() if np.isfinite(a).any()}
        if keypoints:
            people.append(Person2D(keypoints=keypoints, id=_person_id(p.get("person_id", -1))))
    return people


def frame_number(path: Path) -> int:
    """The frame number of a detection file: the last run of digits in its name (cam01.0042.json,
    cam01_000000000042_keypoints.json -> 42)."""
    runs = _DIGITS.findall(path.stem)
    if not runs:
        raise ValueError(f"{path}: no frame number in the file name")
    return int(runs[-1])


def _name_key(name: str) -> str:
    """A camera name compared loosely: case, punctuation, the _json suffix and leading zeros ignored."""
    name = name.lower()
    if name.endswith(FOLDER_SUFFIX):
        name = name[: -len(FOLDER_SUFFIX)]
    name = re.sub(r"[^a-z0-9]", "", name)
    return re.sub(r"[0-9]+", lambda m: str(int(m.group())), name)


def match_camera_folders(folders: Sequence[str], cameras: Sequence[str]) -> dict[str, str]:
    """folder name -> calibration camera name, matching exactly, then loosely (cam01_json ~ cam_01).
    Every folder must match exactly one camera, and no camera two folders."""
    keys: dict[str, list[str]] = {}
    for c in cameras:
        keys.setdefault(_name_key(c), []).append(c)
    out: dict[str, str] = {}
    unmatched = []
    for f in folders:
        if f in cameras:
            out[f] = f
            continue
        stripped = f[: -len(FOLDER_SUFFIX)] if f.endswith(FOLDER_SUFFIX) else f
        candidates = [stripped] if stripped in cameras else keys.get(_name_key(f), [])
        if len(candidates) == 1:
            out[f] = candidates[0]
        else:
            unmatched.append(f if not candidates else f"{f} (ambiguous: {', '.join(candidates)})")
    if unmatched:
        raise ValueError(f"camera folders {', '.join(unmatched)} match no calibration camera "
                         f"(cameras: {', '.join(cameras)}); pass folder_to_camera={{folder: camera}}")
    taken: dict[str, str] = {}
    for f, c in out.items():
        if c in taken:
            raise ValueError(f"camera folders {taken[c]} and {f} both match camera {c!r}; "
                             "pass folder_to_camera={folder: camera}")
        taken[c] = f
    return out


def is_openpose_folder(path: Path) -> bool:
    """Claims every folder (the detections family's test; the reader says what is wrong with one)."""
    return path.is_dir()


def read_openpose_sequence(root: str | os.PathLike, layout: Optional[str] = None,
                           cameras: Optional[Sequence[str]] = None,
                           folder_to_camera: Optional[Mapping[str, str]] = None) -> DetectionSequence:
    """Detections of a multi-camera capture: `root` holds one folder of OpenPose JSON files per
    camera (or is itself one camera's folder).

    Frame numbers come from the file names (`frame_number`); camera names from the folders: by
    `folder_to_camera` when given, else matched to the calibration's `cameras`
    (`match_camera_folders`), else the folder name without its "_json" suffix. A camera with no
    file for a frame has no entry for that frame; a file with nobody in it is an empty list.
    """
    root = Path(root)
    if not root.is_dir():
        raise ValueError(f"{root}: not a folder of OpenPose detections")
    folders = sorted(p for p in root.iterdir() if p.is_dir() and any(p.glob("*.json")))
    if not folders:
        if not any(root.glob("*.json")):
            raise ValueError(f"{root}: no OpenPose .json files, nor folders of them")
        folders = [root]
    names = [f.name for f in folders]
    if folder_to_camera is not None:
        missing = [n for n in names if n not in folder_to_camera]
        if missing:
            raise ValueError(f"folder_to_camera: no camera given for folder(s) {', '.join(missing)}")
        mapping = {n: folder_to_camera[n] for n in names}
        if cameras is not None:
            unknown = sorted({c for c in mapping.values() if c not in cameras})
            if unknown:
                raise ValueError(f"folder_to_camera: {', '.join(unknown)} not among the calibration's "
                                 f"cameras ({', '.join(cameras)})")
        if len(set(mapping.values())) != len(mapping):
            raise ValueError("folder_to_camera: two folders map to the same camera")
    elif cameras is not None:
        mapping = match_camera_folders(names, cameras)
    else:
        mapping = {n: n[: -len(FOLDER_SUFFIX)] if n.endswith(FOLDER_SUFFIX) and len(n) > len(FOLDER_SUFFIX)
                   else n for n in names}
    order = list(cameras) if cameras is not None else sorted(mapping.values())
    seq_cameras = [c for c in order if c in set(mapping.values())]
    frames: dict[int, dict[str, list[Person2D]]] = {}
    for folder in folders:
        camera = mapping[folder.name]
        seen: dict[int, Path] = {}
        for path in sorted(folder.glob("*.json")):
            f = frame_number(path)
            if f in seen:
                raise ValueError(f"{path}: frame {f} again (also {seen[f].name})")
            seen[f] = path
            frames.setdefault(f, {})[camera] = read_openpose_json(path, layout)
    return DetectionSequence(cameras=seq_cameras, frames=dict(sorted(frames.items())), source=str(root),
                             frame_files=True)


OPENPOSE_VERSION = 1.3


def openpose_file_path(root: str | os.PathLike, camera: str, frame: int) -> Path:
    """Where OpenPose puts a camera's frame: root/<camera>_json/<camera>_<12 digits>_keypoints.json."""
    return Path(root) / f"{camera}{FOLDER_SUFFIX}" / f"{camera}_{frame:012d}_keypoints.json"


def _flat(a: np.ndarray) -> list[float]:
    """(N, 3) x, y, confidence with NaN rows -> OpenPose's flat list, undetected as (0, 0, 0)."""
    a = np.where(np.isfinite(a).all(axis=1, keepdims=True), a, 0.0)
    return [round(float(v), 4) for v in a.ravel()]


def openpose_dict(people: Sequence[Person2D], layout: str = "BODY_25") -> dict:
    """OpenPose JSON of one image. The body is written in `layout` (BODY_25 or BODY_25B, whose
    order is our convention's); hands and face when the person has them, else empty arrays.
    person_id is the person's id, or -1 (OpenPose without tracking)."""
    name = normalise_layout(layout)
    conv, mapping = BODY_LAYOUTS[name]
    if mapping is not None:
        raise ValueError(f"layout: {name} is read through a mapping and is not written; use BODY_25 or BODY_25B")
    out = []
    for p in people:
        entry: dict = {"person_id": [-1 if p.id is None else int(p.id)]}
        entry["pose_keypoints_2d"] = _flat(p.keypoints[conv]) if conv in p.keypoints else []
        for field, part in PART_FIELDS.items():
            entry[field] = _flat(p.keypoints[part]) if part in p.keypoints else []
        for field in ("pose_keypoints_3d", "face_keypoints_3d", "hand_left_keypoints_3d", "hand_right_keypoints_3d"):
            entry[field] = []
        out.append(entry)
    return {"version": OPENPOSE_VERSION, "people": out}


def write_openpose_json(path: str | os.PathLike, people: Sequence[Person2D], layout: str = "BODY_25") -> None:
    """Write one image's people as OpenPose JSON (validated, whole or not at all)."""
    data = openpose_dict(people, layout)
    validate_written(data, SCHEMA, f"{path} (being written)")
    write_text(path, json.dumps(data, separators=(",", ":")))

"""CMU Panoptic Studio 3D keypoints (body, hands, face per HD frame) -> {person id: {convention: (N, 4)}}.

    people = read_panoptic_frame("171204_pose1", 400)   # body + hands + face merged by subject id

Registered as the "panoptic" format of io/keypoints3d.py (`is_panoptic_sequence`,
`read_panoptic_sequence`).

Files of a sequence folder (panoptic-toolbox README and python demos):
    hdPose3d_stage1_coco19/body3DScene_<frame:08d>.json   bodies[].joints19: 19 x (x, y, z, confidence)
    hdHand3d/handRecon3D_hd<frame:08d>.json                people[].left_hand / right_hand
    hdFace3d/faceRecon3D_hd<frame:08d>.json                people[].face70
Hand and face parts carry `landmarks` (N x (x, y, z) flattened) and per landmark `averageScore`
(the mean 2D detection score), `averageReproError`, `validity` and `visibility` (the camera
indices that saw the point). Everything is in centimetres in the dome's world frame (y down);
we convert to metres and keep the frame. A point is missing (NaN row) when its confidence or
averageScore is <= 0, its validity is 0/false, or no camera saw it. Subjects with a negative id
(not associated to a body) are left out.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from ..schemas import validate
from .keypoint_mapping import convention_size
from .text_files import read_json

CENTIMETRE = 0.01
BODY_DIR, HAND_DIR, FACE_DIR = "hdPose3d_stage1_coco19", "hdHand3d", "hdFace3d"
HAND_PARTS = {"left_hand": "hand21_left", "right_hand": "hand21_right"}
FACE_PART = ("face70", "face70")   # (field, convention)

People3D = dict[int, dict[str, np.ndarray]]


def body_path(sequence: str | os.PathLike, frame: int) -> Path:
    return Path(sequence) / BODY_DIR / f"body3DScene_{frame:08d}.json"


def hand_path(sequence: str | os.PathLike, frame: int) -> Path:
    return Path(sequence) / HAND_DIR / f"handRecon3D_hd{frame:08d}.json"


def face_path(sequence: str | os.PathLike, frame: int) -> Path:
    return Path(sequence) / FACE_DIR / f"faceRecon3D_hd{frame:08d}.json"


def _add(people: People3D, pid: int, conv: str, a: np.ndarray, where: str) -> None:
    if conv in people.setdefault(pid, {}):
        raise ValueError(f"{where}: id {pid} appears twice")
    people[pid][conv] = a


def read_panoptic_body3d(path: str | os.PathLike) -> People3D:
    """body3DScene_<frame>.json -> {id: {"coco19": (19, 4)}}, metres, confidence as given."""
    path = Path(path)
    data = read_json(path)
    validate(data, "panoptic_body3d", str(path))
    people: People3D = {}
    for i, b in enumerate(data["bodies"]):
        if b["id"] < 0:
            continue
        a = np.asarray(b["joints19"], dtype=np.float64).reshape(convention_size("coco19"), 4)
        a[:, :3] *= CENTIMETRE
        a[~(a[:, 3] > 0)] = np.nan
        _add(people, b["id"], "coco19", a, f"{path}: bodies[{i}]")
    return people


def _part(part: dict, conv: str) -> np.ndarray:
    """One hand or face: landmarks and their scores -> (N, 4), metres, NaN rows missing."""
    n = convention_size(conv)
    a = np.empty((n, 4))
    a[:, :3] = np.asarray(part["landmarks"], dtype=np.float64).reshape(n, 3) * CENTIMETRE
    a[:, 3] = part["averageScore"]
    missing = ~(a[:, 3] > 0) | ~np.isfinite(a).all(axis=1)
    if "validity" in part:
        missing |= ~np.asarray(part["validity"], dtype=bool)
    seen_by = part.get("visibility", part.get("visible"))
    if seen_by is not None:
        missing |= np.array([len(cams) == 0 for cams in seen_by])
    a[missing] = np.nan
    return a


def read_panoptic_hand3d(path: str | os.PathLike) -> People3D:
    """handRecon3D_hd<frame>.json -> {id: {"hand21_left": (21, 4), "hand21_right": (21, 4)}}
    (a hand the file does not have is absent), confidence = averageScore."""
    path = Path(path)
    data = read_json(path)
    validate(data, "panoptic_hand3d", str(path))
    people: People3D = {}
    for i, p in enumerate(data["people"]):
        if p["id"] < 0:
            continue
        for field, conv in HAND_PARTS.items():
            if field in p:
                _add(people, p["id"], conv, _part(p[field], conv), f"{path}: people[{i}]")
    return people


def read_panoptic_face3d(path: str | os.PathLike) -> People3D:
    """faceRecon3D_hd<frame>.json -> {id: {"face70": (70, 4)}}, confidence = averageScore."""
    path = Path(path)
    data = read_json(path)
    validate(data, "panoptic_face3d", str(path))
    field, conv = FACE_PART
    people: People3D = {}
    for i, p in enumerate(data["people"]):
        if p["id"] < 0 or field not in p:
            continue
        _add(people, p["id"], conv, _part(p[field], conv), f"{path}: people[{i}]")
    return people


def read_panoptic_frame(sequence: str | os.PathLike, frame: int) -> People3D:
    """Body, hands and face of one HD frame merged by subject id. A part file that is absent
    (Panoptic has no hands or faces for many sequences) adds nothing; if none of the three
    exists the frame is an error. Parts of ids without a body are kept."""
    sequence = Path(sequence)
    if not sequence.is_dir():
        raise ValueError(f"{sequence}: not a Panoptic sequence folder")
    readers = ((body_path(sequence, frame), read_panoptic_body3d),
               (hand_path(sequence, frame), read_panoptic_hand3d),
               (face_path(sequence, frame), read_panoptic_face3d))
    found = [(p, read) for p, read in readers if p.is_file()]
    if not found:
        raise ValueError(f"{sequence}: frame {frame}: none of "
                         f"{', '.join(str(p.relative_to(sequence)) for p, _ in readers)}")
    merged: People3D = {}
    for p, read in found:
        for pid, parts in read(p).items():
            for conv, a in parts.items():
                _add(merged, pid, conv, a, str(p))
    return dict(sorted(merged.items()))


def panoptic_frames(sequence: str | os.PathLike) -> list[int]:
    """HD frame numbers that have a body file (the frames a sequence has 3D keypoints for)."""
    folder = Path(sequence) / BODY_DIR
    if not folder.is_dir():
        raise ValueError(f"{sequence}: no {BODY_DIR}/ folder")
    prefix = "body3DScene_"
    return sorted(int(p.stem[len(prefix):]) for p in folder.glob(f"{prefix}*.json")
                  if p.stem[len(prefix):].isdigit())


def is_panoptic_sequence(path: Path) -> bool:
    """A folder with a hdPose3d_stage1_coco19/ folder (the 3D keypoints family's test)."""
    return path.is_dir() and (path / BODY_DIR).is_dir()


def read_panoptic_sequence(sequence: str | os.PathLike,
                           frames: Optional[Callable[[list[int]], list[int]]] = None) -> dict[int, People3D]:
    """frame -> people of every HD frame with a body file, or only of those `frames` picks from
    them (a sequence has thousands; each is read on its own)."""
    have = panoptic_frames(sequence)
    return {f: read_panoptic_frame(sequence, f) for f in (frames(have) if frames is not None else have)}

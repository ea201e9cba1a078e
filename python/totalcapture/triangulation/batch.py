"""Inputs checked and undistorted once, and the per-point arrays the triangulation runs on.

`prepare` validates cameras and detections (errors name the argument and where in it), orders
the views as `detections.cameras`, and undistorts every detection of a camera in one OpenCV call.
`build_batch` lays the associated people of all frames out as one `Observations` of M rows (one
per keypoint of each person, frame and convention) x V views, so the triangulation is a few
numpy passes over the whole sequence instead of a loop over points.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Optional, Sequence, Union

import numpy as np

from ..cameras.camera import Camera
from ..cameras.detections import DetectionSequence, Person2D
from ..keypoints.regressors import list_conventions, load_convention
from .views import Observations, ViewGeometry, distortion_jacobian


@dataclass
class Detection:
    """One person seen by one camera, undistorted; arrays per convention, NaN where missing."""
    uv: dict[str, np.ndarray]       # (N, 2) ideal pixels
    raw: dict[str, np.ndarray]      # (N, 2) image pixels, as detected
    conf: dict[str, np.ndarray]     # (N,) confidence, 0 where missing
    jac: dict[str, np.ndarray]      # (N, 2, 2) distortion Jacobian
    id: Optional[int] = None


@dataclass
class PreparedSequence:
    names: list[str]                             # views, in detections.cameras order
    geom: ViewGeometry
    sizes: dict[str, int]                        # convention -> number of keypoints
    frames: dict[int, list[list[Detection]]]     # frame -> view -> detections
    known: set = field(default_factory=set)      # conventions with a table in data_schema/


@dataclass
class PersonRef:
    """One person of one frame: which detection of each view is theirs."""
    frame: int
    sources: dict[int, int]                      # view index -> index in that view's detections
    source_id: Optional[int] = None


@dataclass
class Group:
    person: int                                  # index into PointBatch.persons
    convention: str
    rows: slice


@dataclass
class PointBatch:
    obs: Observations
    persons: list[PersonRef]
    groups: list[Group]
    fixes: dict[int, list[str]] = field(default_factory=dict)    # person -> left/right swaps done

    def rows_of(self, conventions) -> np.ndarray:
        """Row indices of the groups of these conventions."""
        idx = [np.arange(g.rows.start, g.rows.stop) for g in self.groups if g.convention in conventions]
        return np.concatenate(idx) if idx else np.zeros(0, dtype=np.int64)


def _camera_list(cameras: Union[Sequence[Camera], Mapping[str, Camera]]) -> dict[str, Camera]:
    items = list(cameras.values()) if isinstance(cameras, Mapping) else list(cameras)
    out: dict[str, Camera] = {}
    for i, c in enumerate(items):
        if not isinstance(c, Camera):
            raise TypeError(f"cameras[{i}]: expected a totalcapture.cameras.Camera, got {type(c).__name__}")
        if c.name in out:
            raise ValueError(f"cameras: the name {c.name!r} is used twice")
        out[c.name] = c
    if not out:
        raise ValueError("cameras: no camera given")
    return out


def prepare(cameras: Union[Sequence[Camera], Mapping[str, Camera]], detections: DetectionSequence,
            min_confidence: float) -> PreparedSequence:
    if not isinstance(detections, DetectionSequence):
        raise TypeError(f"detections: expected a DetectionSequence, got {type(detections).__name__}")
    by_name = _camera_list(cameras)
    names = list(detections.cameras)
    if len(set(names)) != len(names):
        raise ValueError(f"detections.cameras: a camera is listed twice: {names}")
    unknown = [n for n in names if n not in by_name]
    if unknown:
        raise ValueError(f"detections.cameras: {', '.join(map(repr, unknown))} not in the calibration "
                         f"(cameras: {', '.join(by_name)})")
    if len(names) < 2:
        raise ValueError(f"detections.cameras: triangulation needs at least 2 cameras, got {names}")
    view_of = {n: i for i, n in enumerate(names)}
    known = set(list_conventions())
    sizes: dict[str, int] = {}
    # Pass 1: check shapes, collect every camera's points for one undistortion call each.
    per_view: list[list[tuple[int, int, str, np.ndarray]]] = [[] for _ in names]
    for f, cams in detections.frames.items():
        for cam, people in cams.items():
            if cam not in view_of:
                raise ValueError(f"detections.frames[{f}]: camera {cam!r} is not in detections.cameras")
            for i, p in enumerate(people):
                if not isinstance(p, Person2D):
                    raise TypeError(f"detections.frames[{f}][{cam!r}][{i}]: expected a Person2D")
                for conv, a in p.keypoints.items():
                    where = f"detections.frames[{f}][{cam!r}][{i}].keypoints[{conv!r}]"
                    a = np.asarray(a, dtype=np.float64)
                    if conv not in sizes:
                        sizes[conv] = (load_convention(conv)["num_keypoints"] if conv in known
                                       else a.shape[0] if a.ndim == 2 else -1)
                    if a.shape != (sizes[conv], 3):
                        raise ValueError(f"{where}: expected shape ({sizes[conv]}, 3) (x, y, confidence), "
                                         f"got {a.shape}")
                    per_view[view_of[cam]].append((f, i, conv, a))
    frames: dict[int, list[list[Detection]]] = {}
    for f, cams in detections.frames.items():
        frames[f] = [[] for _ in names]
        for cam, people in cams.items():
            frames[f][view_of[cam]] = [Detection({}, {}, {}, {}, p.id) for p in people]
    cam_objs = [by_name[n] for n in names]
    for v, entries in enumerate(per_view):
        if not entries:
            continue
        allp = np.concatenate([a for *_, a in entries])
        conf = np.nan_to_num(allp[:, 2], nan=0.0)
        ok = np.isfinite(allp[:, :2]).all(axis=1) & (conf > 0) & (conf >= min_confidence)
        raw = np.where(ok[:, None], allp[:, :2], np.nan)
        uv = cam_objs[v].undistort(raw)
        jac = distortion_jacobian(cam_objs[v], uv)
        conf = np.where(ok & np.isfinite(uv).all(axis=1), conf, 0.0)
        s = 0
        for f, i, conv, a in entries:
            d = frames[f][v][i]
            n = len(a)
            d.uv[conv], d.raw[conv], d.conf[conv], d.jac[conv] = uv[s:s + n], raw[s:s + n], conf[s:s + n], jac[s:s + n]
            s += n
    return PreparedSequence(names, ViewGeometry(cam_objs), sizes, frames, known)


def build_batch(prep: PreparedSequence, persons: list[PersonRef],
                companions: Optional[Mapping[str, str]] = None) -> PointBatch:
    """One row per keypoint of every (person, convention); columns are the views.
    companions: a convention -> its twin, added (empty) when only one is present, so a view's
    left hand can move to the right hand's rows."""
    companions = dict(companions or {})
    for c, twin in companions.items():
        if c in prep.sizes and twin not in prep.sizes:
            prep.sizes[twin] = load_convention(twin)["num_keypoints"]
    groups: list[Group] = []
    m = 0
    for p_i, p in enumerate(persons):
        convs = {c for v, d in p.sources.items() for c in prep.frames[p.frame][v][d].uv}
        convs |= {companions[c] for c in convs if c in companions}
        for c in sorted(convs):
            n = prep.sizes[c]
            groups.append(Group(p_i, c, slice(m, m + n)))
            m += n
    V = len(prep.names)
    uv = np.full((m, V, 2), np.nan)
    raw = np.full((m, V, 2), np.nan)
    conf = np.zeros((m, V))
    jac = np.zeros((m, V, 2, 2))
    jac[..., 0, 0] = jac[..., 1, 1] = 1.0
    for g in groups:
        p = persons[g.person]
        for v, d in p.sources.items():
            det = prep.frames[p.frame][v][d]
            if g.convention in det.uv:
                uv[g.rows, v] = det.uv[g.convention]
                raw[g.rows, v] = det.raw[g.convention]
                conf[g.rows, v] = det.conf[g.convention]
                jac[g.rows, v] = det.jac[g.convention]
    return PointBatch(Observations(uv, raw, conf, jac), persons, groups)

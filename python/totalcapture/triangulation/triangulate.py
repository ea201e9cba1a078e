"""`triangulate_sequence`: multi-view 2D detections -> per frame, per person 3D keypoints.

Steps (each in its own module):
  1. check and undistort every detection (batch.prepare);
  2. associate detections across views into people, per frame (associate);
  3. triangulate the body points (robust: RANSAC over views, weighted DLT, LM refinement),
     swap flipped left/right body points per view and triangulate them again (passes.body_pass,
     hand_sides);
  4. check the cameras leave-one-out on the body points and exclude the ones that disagree
     (camera_check); without them, people are re-associated (if any view had several) and
     step 3 is redone;
  5. swap mislabelled hands per view against the body's (or the hands' own) wrists (hand_sides);
  6. triangulate everything (robust); check the hands once more, whole hand against whole hand,
     and triangulate them again if a view swapped (5 and 6: passes.final_pass);
  7. give people ids stable over frames (associate.assign_identities, on the body keypoints
     two frames share; numbered in order of first appearance in the frames given).
The output per person is {convention: (N, 4) x, y, z metres, confidence} as fit_frame takes it,
with per-point diagnostics.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Mapping, Optional, Sequence, Union

import numpy as np

from ..cameras.camera import Camera
from ..cameras.detections import DetectionSequence
from .associate import assign_identities, associate_sequence, body_conventions
from .batch import build_batch, prepare
from .camera_check import CameraCheck, check_cameras_prepared
from .hand_sides import hand_conventions
from .options import TriangulationOptions
from .passes import body_pass, final_pass


@dataclass
class Person3D:
    id: int                                        # stable over frames (see associate.py)
    keypoints: dict[str, np.ndarray]               # convention -> (N, 4) x, y, z (m), confidence; NaN = missing
    views_used: dict[str, np.ndarray]              # convention -> (N, V) bool, V = TriangulationResult.cameras
    reprojection_px: dict[str, np.ndarray]         # convention -> (N, V) image-pixel error of each detection
    #                                                (used, rejected, or of an excluded camera), NaN where
    #                                                none (or below min_confidence) or the point is missing
    sources: dict[str, int]                        # camera -> index of this person's Person2D in that view
    fixes: list[str] = field(default_factory=list)  # left/right swaps applied, e.g. "cam2: hands swapped"


@dataclass
class TriangulationResult:
    cameras: list[str]                             # view order of the per-view arrays
    frames: dict[int, list[Person3D]]              # every frame of the detections (maybe no one);
    #                                                people with no point triangulated are left out
    camera_median_px: dict[str, float]             # median error of each camera's *used* detections (NaN: none)
    camera_check: Optional[CameraCheck]            # leave-one-out errors, excluded cameras and why
    excluded_cameras: list[str]                    # left out of the triangulation (camera_check)
    options: TriangulationOptions
    seconds: float
    warnings: list[str] = field(default_factory=list)   # what the caller should be told: cameras the
    #                                                      check could not judge (camera_check.unjudged)

    def person(self, frame: int, person_id: int) -> Optional[Person3D]:
        return next((p for p in self.frames.get(frame, []) if p.id == person_id), None)

    def track(self, person_id: int) -> dict[int, dict[str, np.ndarray]]:
        """frame -> keypoints of one person over the sequence (frames where they were seen)."""
        return {f: p.keypoints for f, ps in self.frames.items() for p in ps if p.id == person_id}


def triangulate_sequence(cameras: Union[Sequence[Camera], Mapping[str, Camera]], detections: DetectionSequence,
                         options: Optional[TriangulationOptions] = None) -> TriangulationResult:
    """Triangulate every frame and person of `detections` with the calibrated `cameras` (a list
    or a name -> Camera mapping; detections.cameras must all be in it, in any order)."""
    t0 = time.perf_counter()
    opts = options or TriangulationOptions()
    prep = prepare(cameras, detections, opts.min_confidence)
    names, V = prep.names, len(prep.names)
    active = np.ones(V, dtype=bool)
    hands = hand_conventions()
    companions = {hands[0]: hands[1], hands[1]: hands[0]} if hands else {}
    body = body_conventions(prep)
    persons = associate_sequence(prep, opts, active)
    batch = build_batch(prep, persons, companions)
    # Body flips are fixed before the camera check: a camera whose detector mirrors the person
    # is not a bad calibration.
    first = body_pass(batch, prep, opts, active, body)
    check = None
    if opts.check_cameras and V >= 3:
        check = check_cameras_prepared(prep, batch, opts, active, body)
        if check.excluded:
            for n in check.excluded_names:
                active[names.index(n)] = False
            if any(len(views[v]) > 1 for views in prep.frames.values() for v in range(V)):
                batch = build_batch(prep, associate_sequence(prep, opts, active), companions)
            first = body_pass(batch, prep, opts, active, body)
    est = final_pass(batch, prep, opts, active, body, first)

    # Identities: tracked on each person's triangulated body keypoints (all conventions without a body).
    per_person: dict[int, list] = {}
    for g in batch.groups:
        per_person.setdefault(g.person, []).append(g)
    track_convs = [c for c in body if c in prep.sizes]
    tracked = []
    for p_i in range(len(batch.persons)):
        by_conv = {g.convention: g.rows for g in per_person.get(p_i, [])}
        tracked.append(np.concatenate([est.X[by_conv[c]] if c in by_conv else np.full((prep.sizes[c], 3), np.nan)
                                       for c in track_convs]) if track_convs else np.full((1, 3), np.nan))
    ids = assign_identities([p.frame for p in batch.persons], tracked,
                            [p.source_id for p in batch.persons], opts)
    frames: dict[int, list[Person3D]] = {f: [] for f in sorted(prep.frames)}
    for p_i, ref in enumerate(batch.persons):
        kp, used, err = {}, {}, {}
        for g in per_person.get(p_i, []):
            r = g.rows
            kp[g.convention] = np.concatenate([est.X[r], est.confidence[r, None]], axis=1)
            kp[g.convention][~np.isfinite(est.X[r]).all(axis=1)] = np.nan
            used[g.convention] = est.used[r].copy()
            err[g.convention] = est.errors_px[r].copy()
        if not any(np.isfinite(a[:, 0]).any() for a in kp.values()):
            continue                                  # nothing triangulated: not a 3D person
        frames[ref.frame].append(Person3D(ids[p_i], kp, used, err, {names[v]: d for v, d in ref.sources.items()},
                                          batch.fixes.get(p_i, [])))
    for f in frames:
        frames[f].sort(key=lambda p: p.id)

    cam_med = {}
    for v, n in enumerate(names):
        e = est.errors_px[:, v][est.used[:, v]]
        cam_med[n] = float(np.median(e)) if len(e) else float("nan")
    warnings = check.warnings() if check is not None else []
    if opts.check_cameras and V < 3:
        warnings.append(f"camera check: not done, it needs at least 3 cameras ({V} given)")
    return TriangulationResult(names, frames, cam_med, check, [n for n in names if not active[names.index(n)]],
                               opts, time.perf_counter() - t0, warnings)

"""A person's motion over a run: per-frame parameters, costs and keypoints, gaps, frame times.

Every file format exports from this. Rows follow the run's frames; a frame where the person was
not fitted (failed, or not there) has NaN parameters and `fitted` False. Animation formats need
one skeleton, so they bake one identity per person (`identity_params`): the one the person's
fits hold over most frames (warm starts hold it after the first frames, METHOD.md 5);
`identity_deviation_m` says how far each frame's own mesh is from that (0 where it is held).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from ..io.frame_rate import capture_frame_rate
from ..model.frank_model import FrankModel
from .run_reader import RunError, RunFolder, read_fit

IDENTITY_BLOCKS = ("body_identity", "face_identity", "hand_identity")


@dataclass
class PersonMotion:
    person: int
    frames: np.ndarray                       # (F,) the run's frame ids
    times: np.ndarray                        # (F,) seconds from the run's first frame
    frame_rate: float
    frame_rate_source: str
    fitted: np.ndarray                       # (F,) bool
    status: list[str]                        # per frame: fitted, failed or absent
    params: np.ndarray                       # (F, P) as fitted, NaN rows where not fitted
    term_costs: dict[str, np.ndarray]        # term -> (F,), NaN where not fitted
    keypoints: dict[str, np.ndarray]         # convention -> (F, K, 3) fitted model keypoints
    residuals_m: dict[str, np.ndarray]       # convention -> (F, K), NaN where missing
    reprojection_px: dict[str, np.ndarray]   # camera -> (F,) median reprojection of the fit
    notes: dict[int, list[str]] = field(default_factory=dict)   # frame -> failure reasons, input changes
    identity_params: Optional[np.ndarray] = None   # (P,) the baked identity (other blocks zero)

    @property
    def num_frames(self) -> int:
        return len(self.frames)

    def baked(self, model: FrankModel) -> np.ndarray:
        """(F, P) the parameters with the person's one identity (NaN rows where not fitted)."""
        out = self.params.copy()
        for b in IDENTITY_BLOCKS:
            out[:, model.block(b)] = self.identity_params[model.block(b)]
        out[~self.fitted] = np.nan
        return out


def frame_rate_of(run: RunFolder, fps: Optional[float] = None) -> tuple[float, str]:
    """fps if given, else run.json's frame_rate, else what the run's inputs say; RunError if none."""
    if fps is not None:
        if not (np.isfinite(fps) and fps > 0):
            raise RunError(f"fps: expected a positive frame rate, got {fps}")
        return float(fps), "given"
    rec = run.run.get("frame_rate")
    if isinstance(rec, dict) and isinstance(rec.get("fps"), (int, float)) and rec["fps"] > 0:
        return float(rec["fps"]), str(rec.get("source", "run.json"))
    found = capture_frame_rate(run.run.get("inputs") or {})
    if found is None:
        raise RunError(f"{run.path / 'run.json'}: frame_rate: the run records none and its inputs carry none "
                       f"(OpenPose folders and frame files have no rate); give the frame rate")
    return found


def read_motion(run: RunFolder, model: FrankModel, person: int, fps: Optional[float] = None,
                frame_rate: Optional[tuple[float, str]] = None) -> PersonMotion:
    """The person's motion over all the run's frames."""
    rate, source = frame_rate or frame_rate_of(run, fps)
    frames = np.array(run.frame_ids, dtype=np.int64)
    F, P = len(frames), model.num_params
    files = run.fit_files[person]
    params = np.full((F, P), np.nan)
    fitted = np.zeros(F, dtype=bool)
    costs: dict[str, np.ndarray] = {}
    kps: dict[str, np.ndarray] = {}
    res: dict[str, np.ndarray] = {}
    reproj: dict[str, np.ndarray] = {}
    notes: dict[int, list[str]] = {}
    for i, frame in enumerate(frames):
        path = files.get(int(frame))
        if path is None:
            continue
        data = read_fit(path, model)
        params[i], fitted[i] = data["params"], True
        _put_frame(data, i, F, costs, kps, res, reproj, path)
        if data.get("input_changes"):
            notes.setdefault(int(frame), []).extend(str(c) for c in data["input_changes"])
    status = [_status(run, int(f), person, ok, notes) for f, ok in zip(frames, fitted)]
    motion = PersonMotion(person=person, frames=frames, times=(frames - frames[0]) / rate, frame_rate=rate,
                          frame_rate_source=source, fitted=fitted, status=status, params=params,
                          term_costs=costs, keypoints=kps, residuals_m=res, reprojection_px=reproj, notes=notes)
    motion.identity_params = held_identity(model, params[fitted])
    return motion


def _put_frame(data: dict, i: int, F: int, costs: dict, kps: dict, res: dict, reproj: dict, path) -> None:
    for term, v in data.get("term_costs", {}).items():
        costs.setdefault(term, np.full(F, np.nan))[i] = float(v)
    for conv, k in data.get("keypoints", {}).items():
        try:
            fitted = np.asarray(k["fitted"], dtype=float).reshape(-1, 3)
            resid = np.array([np.nan if r is None else r for r in k["residual_m"]], dtype=float)
        except (KeyError, TypeError, ValueError):
            raise RunError(f"{path}: keypoints/{conv}: expected fitted (K, 3) and residual_m (K,)") from None
        if conv not in kps:
            kps[conv] = np.full((F, len(fitted), 3), np.nan)
            res[conv] = np.full((F, len(fitted)), np.nan)
        if kps[conv].shape[1] != len(fitted) or len(resid) != len(fitted):
            raise RunError(f"{path}: keypoints/{conv}: {len(fitted)} keypoints, other frames have {kps[conv].shape[1]}")
        kps[conv][i], res[conv][i] = fitted, resid
    for cam, s in (data.get("capture") or {}).get("reprojection", {}).items():
        if isinstance(s, dict) and s.get("median_px") is not None:
            reproj.setdefault(cam, np.full(F, np.nan))[i] = float(s["median_px"])


def _status(run: RunFolder, frame: int, person: int, fitted: bool, notes: dict) -> str:
    if fitted:
        return "fitted"
    for p in run.frame_records.get(frame, {}).get("people", []):
        if p.get("person") == person and p.get("status") != "fitted":
            notes.setdefault(frame, []).append(f"failed: {p.get('reason', '')}")
            return "failed"
    return "absent"


def held_identity(model: FrankModel, fitted_params: np.ndarray) -> np.ndarray:
    """(P,) identity blocks the person holds over most fitted frames (else their per-component
    median), all other blocks zero."""
    sl = [model.block(b) for b in IDENTITY_BLOCKS]
    ids = np.concatenate([fitted_params[:, s] for s in sl], axis=1)
    _, inverse, counts = np.unique(ids, axis=0, return_inverse=True, return_counts=True)
    best = np.argmax(counts)
    row = ids[np.ravel(inverse) == best][0] if counts[best] > 1 else np.median(ids, axis=0)
    out = model.zero_params()
    o = 0
    for s in sl:
        n = s.stop - s.start
        out[s] = row[o:o + n]
        o += n
    return out


def identity_deviation_m(model: FrankModel, motion: PersonMotion) -> np.ndarray:
    """(F,) largest vertex distance between each frame's own fit and its pose on the baked identity."""
    from .frank_forward import forward_frames
    out = np.full(motion.num_frames, np.nan)
    baked = motion.baked(model)
    rows = np.flatnonzero(motion.fitted)
    out[rows] = 0.0
    other = rows[[not np.array_equal(baked[i], motion.params[i]) for i in rows]]
    for i in other:
        a, b = forward_frames(model, np.stack([baked[i], motion.params[i]]))
        out[i] = float(np.linalg.norm(a - b, axis=1).max())
    return out

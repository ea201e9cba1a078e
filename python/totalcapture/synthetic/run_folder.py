"""A synthetic run folder, as `totalcapture fit` writes one, for tests and benchmarks of the
readers of runs (export, report): smooth motion between sampled poses, real fit-result files.

Each person moves from one sampled pose to the next every `key_every` frames (smoothstep, so
joint speeds are continuous), with expressions and hands; the identity is held after the first
`learn_frames` frames (earlier frames drift towards it, as warm starts learn it). Frames listed
in `failed` are written as failed fits (no fit file, a reason in frames/<frame>.json).
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Sequence

import numpy as np

from ..model.keypoint_regressors import keypoint_regressors, regress
from ..io.atomic_file import write_text
from ..model.frank_model import FrankModel
from ..model.model_key import model_key
from .pose_sampler import SamplerOptions, sample_params

RUN_SAMPLER = SamplerOptions(pose_spread=0.2)


def smooth_track(model: FrankModel, frames: int, seed: int, key_every: int = 30,
                 learn_frames: int = 5) -> np.ndarray:
    """(frames, P) parameters of one person."""
    rng = np.random.default_rng(seed)
    keys = [sample_params(model, rng, RUN_SAMPLER) for _ in range(frames // key_every + 2)]
    ident = [model.block(b) for b in ("body_identity", "face_identity", "hand_identity")]
    trans = model.block("translation")
    out = np.empty((frames, model.num_params))
    for f in range(frames):
        k, u = divmod(f / key_every, 1.0)
        s = u * u * (3 - 2 * u)
        out[f] = (1 - s) * keys[int(k)] + s * keys[int(k) + 1]
        out[f, trans] = keys[0][trans] + [0.3 * np.sin(f / 40.0), 0.002 * f, 0.0]
        for sl in ident:
            drift = max(0.0, 1.0 - f / learn_frames) if learn_frames else 0.0
            out[f, sl] = keys[0][sl] * (1.0 + 0.2 * drift)
    return out


def write_synthetic_run(model: FrankModel, out: str | Path, frames: int, people: Sequence[int] = (0,),
                        fps: float = 30.0, failed: Sequence[tuple[int, int]] = (), seed: int = 0,
                        conventions: Sequence[str] = ("body25", "hand21_left", "hand21_right"),
                        finished: bool = True) -> Path:
    """Write run.json, fits/, frames/ and (if finished) summary.json; returns the folder."""
    out = Path(out)
    (out / "fits").mkdir(parents=True, exist_ok=True)
    (out / "frames").mkdir(exist_ok=True)
    regs = keypoint_regressors(model)
    path = str(model.metadata.get("path", ""))
    tracks = {p: smooth_track(model, frames, seed + 17 * p) for p in people}
    bad = set(failed)
    write_text(out / "run.json", json.dumps({
        "format": "totalcapture-capture-run", "format_version": [1, 0], "model": path, "model_key": model_key(model),
        "source": "synthetic (synthetic/run_folder.py)", "frames": frames, "fit_options": {}, "identity_frames": 5,
        "inputs": {"calibration": None, "detections": None, "layout": None, "keypoints3d": None, "frames": None,
                   "videos": None, "exclude_cameras": []},
        "triangulation_options": None, "frame_rate": {"fps": fps, "source": "synthetic"}}, indent=1))
    for f in range(frames):
        record = {"format": "totalcapture-capture-frame", "format_version": [1, 0], "frame": f, "people": []}
        for p in people:
            if (f, p) in bad:
                record["people"].append({"person": p, "status": "failed", "reason": "synthetic failure"})
                continue
            x = tracks[p][f]
            verts = np.asarray(model.forward(x))
            kps = {c: regress(regs[c], verts) for c in conventions}
            costs = {c: float(1.0 + 0.1 * np.sin(f / 7.0 + p)) for c in conventions}
            reproj = {f"cam_{i}": {"median_px": float(5 + i + np.sin(f / 9.0)), "mean_px": 6.0, "points": 20}
                      for i in range(4)}
            write_text(out / "fits" / f"{f:06d}_p{p}.json", json.dumps({
                "format": "totalcapture-fit-result", "format_version": [1, 0], "units": "metre", "model": path,
                "parameters": {b["name"]: x[model.block(b["name"])].tolist() for b in model.blocks},
                "term_costs": costs,
                "keypoints": {c: {"fitted": k.tolist(), "residual_m": [0.01] * len(k), "missing": 0}
                              for c, k in kps.items()},
                "iterations": {"all": 5}, "seconds": 0.01, "input_changes": [], "frame": f,
                "capture": {"person": p, "warm_start": f > 0, "reprojection": reproj}}))
            record["people"].append({"person": p, "status": "fitted", "warm_start": f > 0, "seconds": 0.01,
                                     "iterations": 5, "term_costs": costs, "reprojection": reproj,
                                     "reprojection_median_px": 6.0})
        write_text(out / "frames" / f"{f:06d}.json", json.dumps(record))
    if finished:
        write_text(out / "summary.json", json.dumps({
            "format": "totalcapture-capture-summary", "format_version": [1, 0], "frames": frames,
            "fits": frames * len(people) - len(bad), "failed": len(bad),
            "failures": [{"frame": f, "person": p, "reason": "synthetic failure"} for f, p in sorted(bad)],
            "reprojection_per_camera_median_px": {}}))
    return out

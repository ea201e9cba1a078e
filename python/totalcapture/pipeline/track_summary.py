"""track.json: a tracked run summarised from the files on disk (so a resumed run reports every
frame): what summary.json says of a fit run, and per person the smoothness of the fitted
keypoints and mesh (mean acceleration, mm/frame^2), the flow targets per view and the time per
frame. Ground-truth metrics (evaluation/sequence_metrics.py) are the benchmarks', not this file's."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..evaluation.sequence_metrics import fitted_trajectory, mean_acceleration_mm
from ..fitting.frame_fit import posed_vertices
from ..model.frank_model import FrankModel
from .run_folder import RUN_VERSION, frame_name, params_from_fit, read_fit, summarize_run

VERTEX_STRIDE = 7   # the mesh's acceleration over every 7th vertex: the same mean, a seventh of the posing


def summarize_track(model: FrankModel, out: Path, frame_ids: list[int], fps: float) -> dict:
    base = summarize_run(out, frame_ids)
    base["format"] = "totalcapture-track-summary"
    people: dict[int, dict] = {}
    for frame in frame_ids:
        try:
            rec = json.loads((out / "frames" / f"{frame_name(frame)}.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        for p in rec["people"]:
            person = people.setdefault(p["person"], {"frames": 0, "tracked": 0, "failed": 0, "keypoints": {},
                                                     "vertices": {}, "flow": {}, "flow_seconds": [], "seconds": []})
            if p["status"] != "fitted":
                person["failed"] += 1
                continue
            person["frames"] += 1
            person["tracked"] += int(bool(p.get("warm_start")))
            person["seconds"].append(p["seconds"] + p.get("flow_seconds", 0.0))
            if "flow_seconds" in p:
                person["flow_seconds"].append(p["flow_seconds"])
            for cam, f in p.get("flow", {}).items():
                person["flow"].setdefault(cam, []).append(f)
            data = read_fit(out / "fits" / f"{frame_name(frame)}_p{p['person']}.json")
            x = params_from_fit(model, data) if data is not None else None
            if x is None:
                continue
            person["keypoints"][frame] = {c: np.asarray(k["fitted"], dtype=np.float64) for c, k in data["keypoints"].items()}
            person["vertices"][frame] = posed_vertices(model, x)[::VERTEX_STRIDE]
    base["fps"] = fps
    base["people"] = [person_summary(pid, p, frame_ids) for pid, p in sorted(people.items())]
    kp = [p["keypoint_acceleration_mm"] for p in base["people"] if p["keypoint_acceleration_mm"] is not None]
    base["keypoint_acceleration_mm"] = float(np.mean(kp)) if kp else None
    base["format_version"] = RUN_VERSION
    return base


def keypoint_layout(per_frame: dict[int, dict[str, np.ndarray]]) -> dict[int, np.ndarray]:
    """Each frame's fitted keypoints over every convention any frame has (NaN rows where a frame's
    fit had no targets of one, e.g. hands out of view), so frames line up point by point."""
    sizes: dict[str, int] = {}
    for conv in per_frame.values():
        for c, a in conv.items():
            sizes.setdefault(c, len(a))
    out = {}
    for f, conv in per_frame.items():
        out[f] = np.concatenate([conv[c] if c in conv and len(conv[c]) == n else np.full((n, 3), np.nan)
                                 for c, n in sorted(sizes.items())]) if sizes else np.zeros((0, 3))
    return out


def person_summary(pid: int, p: dict, frame_ids: list[int]) -> dict:
    def accel(positions: dict) -> float | None:
        if len(positions) < 3 or len({v.shape for v in positions.values()}) != 1:
            return None
        a = mean_acceleration_mm(fitted_trajectory(frame_ids, positions))
        return a if np.isfinite(a) else None
    flow = {}
    for cam, entries in sorted(p["flow"].items()):
        kept = [e["kept"] for e in entries]
        final = [e["final_px"] for e in entries if "final_px" in e]
        flow[cam] = {"frames": len(entries), "targets_mean": float(np.mean(kept)),
                     "final_px_median": float(np.median(final)) if final else None}
    return {"person": pid, "frames": p["frames"], "tracked": p["tracked"], "failed": p["failed"],
            "keypoint_acceleration_mm": accel(keypoint_layout(p["keypoints"])), "vertex_acceleration_mm": accel(p["vertices"]),
            "seconds_per_frame_median": float(np.median(p["seconds"])) if p["seconds"] else None,
            "flow_seconds_median": float(np.median(p["flow_seconds"])) if p["flow_seconds"] else None,
            "flow": flow}

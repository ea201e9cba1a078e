"""Tracking against ground truth (issue 19's acceptance): one rendered synthetic sequence fitted
five ways in the same run, and the real captures tracked end to end.

    python bench/bench_tracking.py [--frames 300] [--cameras 4] [--seed 0] [--out DIR] [--real]

Synthetic (`totalcapture studio sequence`: textured renders, detections with 3 px noise and 10 %
missing, the person's shape within the model's bases so that the truth is reachable): cold
per-frame fits, today's warm start, warm start + Butterworth 6 Hz (Pose2Sim's default filter,
zero-phase, on the vertex and keypoint trajectories), tracking (causal, frame by frame) and
tracking + refine; and tracking with one view's frames dropped at random (a camera that drops
frames: those frames unreadable, their flow left out). Reported per method: mean vertex error
(every 5th vertex, mm), vertex and keypoint acceleration error (mm/frame^2, as VIBE reports it),
drift (mean error of the last 50 frames over the first 50) and seconds per frame. With --real:
pose2sim_balancing (4 videos) and caliscope_4cam (no videos: the temporal terms alone) tracked,
refined and fitted, with the keypoints' mean acceleration and the per-camera reprojection.
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

import numpy as np

REAL = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "real"
STRIDE = 5


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--cameras", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--size", default="640x480")
    ap.add_argument("--out", type=Path, default=Path("bench_tracking_out"))
    ap.add_argument("--methods", default="cold,warm,warm_butterworth,track,track_refine,track_dropped")
    ap.add_argument("--real", action="store_true", help="also the real captures")
    ap.add_argument("--skip-synthetic", action="store_true")
    ap.add_argument("--keep", action="store_true", help="reuse a method's finished run in --out (its time not measured)")
    args = ap.parse_args()
    from totalcapture.model.builder.build import build_models
    from totalcapture.model.frank_model import FrankModel
    model = FrankModel.load(build_models(progress=False)["frank"])
    report: dict = {}
    if not args.skip_synthetic:
        report["synthetic"] = synthetic(model, args)
    if args.real:
        report["real"] = real(model, args.out / "real")
    print(json.dumps(report, indent=1, default=float))


def sequence(model, args) -> Path:
    """The rendered sequence (cached under --out by its arguments)."""
    from totalcapture.studio.sequence import SequenceOptions, render_sequence
    w, h = (int(v) for v in args.size.split("x"))
    folder = args.out / f"sequence_f{args.frames}_c{args.cameras}_s{args.seed}_{args.size}"
    render_sequence(model, folder, frames=args.frames, cameras=args.cameras, seed=args.seed, size=(w, h),
                    options=SequenceOptions(off_basis=False), progress=True)
    return folder


def synthetic(model, args) -> dict:
    from totalcapture.evaluation.sequence_metrics import (acceleration_error_mm, butterworth, drift_ratio,
                                                          point_errors_mm)
    from totalcapture.io.sequence_file import read_sequence
    seq = sequence(model, args)
    truth = read_sequence(seq)
    fps = float(truth.manifest["fps"])
    frames = [int(f) for f in truth.frames]
    true_v = np.stack([truth.model_vertices(model, i)[::STRIDE] for i in range(len(frames))])
    true_k = np.stack([np.concatenate([truth.keypoints[c][i] for c in sorted(truth.keypoints)]) for i in range(len(frames))])
    methods = args.methods.split(",")
    runs = {}
    for m in methods:
        if m == "warm_butterworth":
            continue
        runs[m] = run_method(model, m, seq, truth, args.out, fps, args.keep)
    if "warm_butterworth" in methods and "warm" in runs:
        v, k, sec = runs["warm"]
        runs["warm_butterworth"] = (butterworth(v, fps), butterworth(k, fps), sec)
    out = {"fps": fps, "frames": len(frames), "cameras": args.cameras, "sequence": str(seq)}
    for m, (v, k, sec) in runs.items():
        err = point_errors_mm(v, true_v)
        out[m] = {"vertex_error_mm": float(np.nanmean(err)), "vertex_acceleration_error_mm": acceleration_error_mm(v, true_v),
                  "keypoint_acceleration_error_mm": acceleration_error_mm(k, true_k),
                  "drift_last_over_first_50": drift_ratio(err), "seconds_per_frame": sec,
                  "fitted_frames": int(np.isfinite(err).sum())}
        print(f"{m:18s} vertex {out[m]['vertex_error_mm']:6.2f} mm, vertex accel err "
              f"{out[m]['vertex_acceleration_error_mm']:6.2f}, keypoint accel err {out[m]['keypoint_acceleration_error_mm']:6.2f} "
              f"mm/frame^2, drift {out[m]['drift_last_over_first_50']:.3f}, {sec:.3f} s/frame", file=sys.stderr, flush=True)
    ratios = {}
    if "track" in out and "warm" in out:
        ratios["track_vertex_over_warm"] = out["track"]["vertex_error_mm"] / out["warm"]["vertex_error_mm"]
    if "track" in out and "cold" in out:
        ratios["track_vertex_accel_over_cold"] = (out["track"]["vertex_acceleration_error_mm"] /
                                                  out["cold"]["vertex_acceleration_error_mm"])
    if "track_refine" in out and "warm_butterworth" in out:
        ratios["refine_accel_over_butterworth"] = (out["track_refine"]["vertex_acceleration_error_mm"] /
                                                   out["warm_butterworth"]["vertex_acceleration_error_mm"])
        ratios["refine_vertex_over_butterworth"] = (out["track_refine"]["vertex_error_mm"] /
                                                    out["warm_butterworth"]["vertex_error_mm"])
    if "track_dropped" in out and "track" in out:
        ratios["dropped_vertex_over_track"] = out["track_dropped"]["vertex_error_mm"] / out["track"]["vertex_error_mm"]
    out["ratios"] = ratios
    print(json.dumps(ratios, indent=1), file=sys.stderr, flush=True)
    return out


def run_method(model, method: str, seq: Path, truth, out: Path, fps: float, keep: bool = False):
    """(vertices (T, N/STRIDE, 3), keypoints (T, K, 3), seconds per frame) of one method's fits."""
    from totalcapture.pipeline.fit_capture import CaptureFitOptions
    from totalcapture.pipeline.run_capture import run_capture
    from totalcapture.pipeline.run_track import run_track
    from totalcapture.pipeline.track_capture import TrackCaptureOptions
    folder = out / method
    frames = [int(f) for f in truth.frames]
    if keep and any((folder / s).is_file() for s in ("summary.json", "track.json")):
        return trajectories(model, folder, frames, truth) + (float("nan"),)
    shutil.rmtree(folder, ignore_errors=True)
    common = dict(calibration=str(truth.path("calibration")), detections=str(truth.path("detections")),
                  layout=truth.manifest["detections"]["layout"].lower().replace("_", ""), overlays=0)
    t0 = time.perf_counter()
    if method in ("cold", "warm"):
        run_capture(model, folder, options=CaptureFitOptions(warm_start=method == "warm", write_meshes=False,
                                                               progress=False), **common)
    else:
        videos = truth.path("videos")
        if method == "track_dropped":
            videos = dropped_frames(truth, out / "dropped_views")
        run_track(model, folder, videos=str(videos), options=TrackCaptureOptions(write_meshes=False, progress=False),
                  refine=method == "track_refine", fps=fps, **common)
    seconds = (time.perf_counter() - t0) / len(truth.frames)
    return trajectories(model, folder, frames, truth) + (seconds,)


def trajectories(model, folder: Path, frames: list[int], truth):
    """The fits' vertices (every STRIDE-th) and keypoints per frame (NaN where a frame has no fit)."""
    from totalcapture.fitting.frame_fit import posed_vertices
    from totalcapture.model.keypoint_regressors import keypoint_regressors, regress
    from totalcapture.pipeline.run_folder import frame_name, params_from_fit, read_fit
    regs = keypoint_regressors(model)
    conv = sorted(truth.keypoints)
    n_k = sum(truth.keypoints[c].shape[1] for c in conv)
    v = np.full((len(frames), -(-model.num_vertices // STRIDE), 3), np.nan)
    k = np.full((len(frames), n_k, 3), np.nan)
    for i, f in enumerate(frames):
        data = read_fit(folder / "fits" / f"{frame_name(f)}_p0.json")
        x = params_from_fit(model, data) if data is not None else None
        if x is None:
            continue
        verts = posed_vertices(model, x)
        v[i] = verts[::STRIDE]
        k[i] = np.concatenate([regress(regs[c], verts) for c in conv])
    return v, k


def dropped_frames(truth, folder: Path, view: int = 1, fraction: float = 0.1, seed: int = 5) -> Path:
    """The sequence's videos as image folders, one view's frames at random unreadable (a camera
    that drops frames: its flow is left out there)."""
    import cv2
    rng = np.random.default_rng(seed)
    shutil.rmtree(folder, ignore_errors=True)
    names = truth.cameras
    drop = set(rng.choice(len(truth.frames), int(fraction * len(truth.frames)), replace=False).tolist())
    for ci, name in enumerate(names):
        cap = cv2.VideoCapture(str(truth.path("videos") / f"{name}.mp4"))
        target = folder / name
        target.mkdir(parents=True)
        i = 0
        while True:
            ok, img = cap.read()
            if not ok:
                break
            path = target / f"{i:06d}.png"
            if ci == view and i in drop:
                path.write_bytes(b"not an image")
            else:
                cv2.imwrite(str(path), img)
            i += 1
        cap.release()
    return folder


def real(model, out: Path) -> dict:
    """pose2sim (videos: flow) and caliscope (no videos) tracked, refined and fitted."""
    from totalcapture.pipeline.fit_capture import CaptureFitOptions
    from totalcapture.pipeline.run_capture import run_capture
    from totalcapture.pipeline.run_track import run_track
    from totalcapture.pipeline.track_capture import TrackCaptureOptions
    from totalcapture.pipeline.track_summary import summarize_track
    captures = {
        "pose2sim_balancing": dict(calibration=str(REAL / "pose2sim_balancing" / "Calib_qualisys.toml"),
                                   detections=str(REAL / "pose2sim_balancing" / "pose"), layout="body25b",
                                   videos=str(REAL / "pose2sim_balancing" / "videos")),
        "caliscope_4cam": dict(calibration=str(REAL / "caliscope_4cam" / "config.toml"),
                               detections=str(REAL / "caliscope_4cam" / "recordings" / "recording_1" / "HOLISTIC" / "xy_HOLISTIC.csv")),
    }
    report = {}
    for name, inputs in captures.items():
        row = {}
        for method in ("fit", "track", "track_refine"):
            folder = out / name / method
            shutil.rmtree(folder, ignore_errors=True)
            t0 = time.perf_counter()
            if method == "fit":
                s = run_capture(model, folder, options=CaptureFitOptions(write_meshes=False, progress=False), overlays=0,
                                **{k: v for k, v in inputs.items() if k != "videos"})
                fps = (json.loads((folder / "run.json").read_text()).get("frame_rate") or {}).get("fps", 30.0)
                s = summarize_track(model, folder, sorted(int(p.stem) for p in (folder / "frames").glob("*.json")), fps)
            else:
                s = run_track(model, folder, options=TrackCaptureOptions(write_meshes=False, progress=False),
                              refine=method == "track_refine", overlays=0, **inputs)
            row[method] = {"seconds": time.perf_counter() - t0, "fits": s["fits"],
                           "keypoint_acceleration_mm": s["keypoint_acceleration_mm"],
                           "reprojection_per_camera_median_px": s["reprojection_per_camera_median_px"],
                           "people": [{k: p[k] for k in ("person", "frames", "keypoint_acceleration_mm",
                                                          "vertex_acceleration_mm", "seconds_per_frame_median",
                                                          "flow_seconds_median")} for p in s["people"]]}
            print(f"{name} {method}: {row[method]['fits']} fits, keypoint acceleration "
                  f"{row[method]['keypoint_acceleration_mm']} mm/frame^2, {row[method]['seconds']:.1f} s", file=sys.stderr,
                  flush=True)
        for method in ("track", "track_refine"):
            row[f"{method}_accel_over_fit"] = row[method]["keypoint_acceleration_mm"] / row["fit"]["keypoint_acceleration_mm"]
        report[name] = row
    return report


if __name__ == "__main__":
    main()

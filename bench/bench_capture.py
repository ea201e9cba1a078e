"""Benchmark and figures of issue 4: triangulate and fit the real Pose2Sim capture end to end.

    python bench/bench_capture.py [--data ../shared/data/real] [--docs docs/] [--threads 1]

Runs `totalcapture fit` on pose2sim_balancing (4 cameras, 100 frames at 60 fps, BODY_25B) and
prints the time against the issue's budget (100 frames / 60 fps x 20 = 33 s), the triangulation
and fit reprojection errors, and the agreement with Pose2Sim's own triangulation (its TRC) on
the shared markers. With --docs, writes montages of the overlays (4 views side by side) there.
Then the same for caliscope_4cam (267 frames, MediaPipe Holistic): agreement with caliscope's
own xyz_HOLISTIC.csv on body points, and the fit's reprojection errors.
"""
from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np


def _load_fits(out: Path, person: int = 0) -> dict[int, dict]:
    fits = {}
    for p in sorted((out / "fits").glob(f"*_p{person}.json")):
        d = json.loads(p.read_text())
        fits[int(d["frame"])] = d
    return fits


def montage(paths: list[Path], out: Path, width: int = 2400) -> None:
    import cv2
    ims = [cv2.imread(str(p)) for p in paths]
    h = min(im.shape[0] for im in ims)
    ims = [cv2.resize(im, (int(im.shape[1] * h / im.shape[0]), h)) for im in ims]
    row = np.hstack(ims)
    scale = width / row.shape[1]
    row = cv2.resize(row, (width, int(row.shape[0] * scale)), interpolation=cv2.INTER_AREA)
    cv2.imwrite(str(out), row, [cv2.IMWRITE_JPEG_QUALITY, 88])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=Path(__file__).resolve().parents[1].parent / "shared/data/real")
    ap.add_argument("--docs", type=Path, help="write overlay montages here")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    from totalcapture.fitting import FitOptions
    from totalcapture.io.detections_holistic_csv import read_holistic_xyz_csv
    from totalcapture.io.trc_file import pose2sim_trc_keypoints, read_trc
    from totalcapture.model.builder.build import build_models
    from totalcapture.model.frank_model import FrankModel
    from totalcapture.pipeline.fit_capture import CaptureFitOptions
    from totalcapture.pipeline.run_capture import run_capture
    model = FrankModel.load(build_models(progress=False)["frank"])
    opts = CaptureFitOptions(fit=FitOptions(num_threads=args.threads), write_meshes=False, progress=False,
                             resume=False)
    report = {}
    p2s = args.data / "pose2sim_balancing"
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "p2s"
        t = time.perf_counter()
        s = run_capture(model, out, calibration=str(p2s / "Calib_qualisys.toml"), detections=str(p2s / "pose"),
                        layout="body25b", options=opts)
        seconds = time.perf_counter() - t
        # Our triangulation against Pose2Sim's on the markers both have (main participant, id 0).
        trc = pose2sim_trc_keypoints(read_trc(next((p2s / "pose-3d").glob("*.trc"))))
        tri = json.loads((out / "triangulation.json").read_text())
        dists = []
        for f, people in trc.items():
            ours = _triangulated(out, f)
            if ours is None:
                continue
            ref = people[0]["body25b"]
            ok = np.isfinite(ref[:, 0]) & np.isfinite(ours[:, 0])
            dists.append(np.linalg.norm(ours[ok, :3] - ref[ok, :3], axis=1))
        d = np.concatenate(dists) if dists else np.zeros(0)
        report["pose2sim"] = {
            "frames": s["frames"], "fits": s["fits"], "failed": s["failed"],
            "seconds_total": seconds, "budget_s": 100 / 60 * 20,
            "triangulation_seconds": tri["seconds"], "fit_seconds_total": s["fit_seconds_total"],
            "fit_median_ms": s["fit_seconds_median"] * 1e3,
            "triangulation_reprojection_median_px": tri["reprojection_median_px"],
            "triangulation_camera_median_px": tri["camera_median_px"],
            "vs_pose2sim_trc_mean_mm": float(d.mean() * 1e3) if d.size else None,
            "vs_pose2sim_trc_median_mm": float(np.median(d) * 1e3) if d.size else None,
            "fit_reprojection_median_px": s["reprojection_median_px"],
            "fit_reprojection_per_camera_median_px": s["reprojection_per_camera_median_px"],
            "fits_with_warnings": s.get("fits_with_warnings", 0), "camera_problems": s.get("cameras", {}).get("problems", []),
        }
        print("pose2sim", json.dumps(report["pose2sim"], indent=1), flush=True)
        if args.docs:
            out2 = Path(tmp) / "p2s_overlays"
            s2 = run_capture(model, out2, calibration=str(p2s / "Calib_qualisys.toml"), detections=str(p2s / "pose"),
                             layout="body25b", frames="0:100", videos=str(p2s / "videos"), overlays=3, options=opts)
            frames = sorted({Path(o).name.split("_")[0] for o in s2["overlays"]})
            args.docs.mkdir(parents=True, exist_ok=True)
            for fr in frames:
                paths = sorted(out2 / o for o in s2["overlays"] if Path(o).name.startswith(fr))
                montage(paths, args.docs / f"capture_pose2sim_{fr}.jpg")
                print(f"wrote {args.docs / f'capture_pose2sim_{fr}.jpg'}")

        cal = args.data / "caliscope_4cam"
        out = Path(tmp) / "cal"
        t = time.perf_counter()
        s = run_capture(model, out, calibration=str(cal / "config.toml"),
                        detections=str(cal / "recordings/recording_1/HOLISTIC/xy_HOLISTIC.csv"), options=opts)
        seconds = time.perf_counter() - t
        ref = read_holistic_xyz_csv(cal / "recordings/recording_1/HOLISTIC/xyz_HOLISTIC.csv", face_mesh=False)
        dists = []
        for f, kp in ref.items():
            ours = _triangulated(out, f, "mediapipe33")
            if ours is None or "mediapipe33" not in kp:
                continue
            r = kp["mediapipe33"]
            ok = np.isfinite(r[:, 0]) & np.isfinite(ours[:, 0])
            dists.append(np.linalg.norm(ours[ok, :3] - r[ok, :3], axis=1))
        d = np.concatenate(dists) if dists else np.zeros(0)
        tri = json.loads((out / "triangulation.json").read_text())
        report["caliscope"] = {
            "frames": s["frames"], "fits": s["fits"], "failed": s["failed"], "seconds_total": seconds,
            "fit_median_ms": s["fit_seconds_median"] * 1e3,
            "triangulation_reprojection_median_px": tri["reprojection_median_px"],
            "vs_caliscope_xyz_body_median_mm": float(np.median(d) * 1e3) if d.size else None,
            "fit_reprojection_median_px": s["reprojection_median_px"],
            "fit_reprojection_per_camera_median_px": s["reprojection_per_camera_median_px"],
            "fits_with_warnings": s.get("fits_with_warnings", 0), "camera_problems": s.get("cameras", {}).get("problems", []),
        }
        print("caliscope", json.dumps(report["caliscope"], indent=1), flush=True)


def _triangulated(out: Path, frame: int, conv: str = "body25b"):
    """Our triangulated points of person 0 (the frame file the run wrote), or None."""
    p = out / "triangulated" / f"{frame:06d}_p0.json"
    if not p.exists():
        return None
    from totalcapture.io.frame_file import read_frame
    kp = read_frame(p)
    return kp.get(conv)


if __name__ == "__main__":
    main()

"""The tracker's optical flow (tracking.optical_flow): which method is as accurate as the best and
the fastest, on a rendered sequence with ground truth and on the real pose2sim videos.

    PYTHONPATH=python python bench/bench_flow.py --sequence SEQ_DIR [--frames 60] [--cameras 4]
        [--real ../shared/data/real/pose2sim_balancing] [--real-pairs 99] [--threads 1]
        [--settings lk21,dis_medium,...] [--out bench_flow.json]

Synthetic: SEQ_DIR is rendered first if it holds no sequence (`totalcapture studio sequence
--out SEQ_DIR --frames 60 --cameras 4`); evaluation.sequence_flow.flow_settings_check flows the
vertices each camera sees at frame t to t + 1 under every setting and compares with their true
motion: median / p90 error of the points the checks keep, survival (kept / seen), ms per view.
Real: `totalcapture fit` on pose2sim_balancing, then per camera and frame pair the fitted
meshes' visible vertices (ray cast against every person's mesh, facing the camera) are flowed
at full resolution (1088x1920): survival, the round-trip error of the kept points, agreement
between methods, ms per view; also the time to decode a frame of the four videos. Times are per
view (one camera's image pair) with OpenCV on --threads threads; CPU milliseconds are reported
beside wall milliseconds because the machine is shared (see BENCHMARKS.md).
"""
from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import tempfile
import time
from pathlib import Path
from typing import Optional

import numpy as np

SETTINGS = {
    "lk21": dict(method="lk", lk_window_px=21),
    "lk15": dict(method="lk", lk_window_px=15),
    "lk11": dict(method="lk", lk_window_px=11),
    "lk7": dict(method="lk", lk_window_px=7),
    "dis_medium": dict(method="dis", dis_preset="medium"),
    "dis_fast": dict(method="dis", dis_preset="fast"),
    "dis_ultrafast": dict(method="dis", dis_preset="ultrafast"),
    "dis_medium_x2": dict(method="dis", dis_preset="medium", downscale=2.0),
    "dis_fast_x2": dict(method="dis", dis_preset="fast", downscale=2.0),
    "rlof21": dict(method="rlof", lk_window_px=21),
    "rlof15": dict(method="rlof", lk_window_px=15),
    "lk21_no_correlation": dict(method="lk", lk_window_px=21, min_correlation=-1.0),
    "lk11_no_correlation": dict(method="lk", lk_window_px=11, min_correlation=-1.0),
    "lk11_correlation_0.7": dict(method="lk", lk_window_px=11, min_correlation=0.7),
    "lk11_texture_2": dict(method="lk", lk_window_px=11, min_texture=2.0),
    "lk21_whole_frame": dict(method="lk", lk_window_px=21, roi_margin_px=0.0),
    "dis_medium_whole_frame": dict(method="dis", dis_preset="medium", roi_margin_px=0.0),
}


class CpuClock:
    """Wall and process CPU seconds of a block."""

    def __enter__(self):
        self.wall, self.cpu = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc):
        self.wall, self.cpu = time.perf_counter() - self.wall, time.process_time() - self.cpu


def synthetic(seq: Path, frames: int, cameras: int, settings: dict) -> dict:
    from totalcapture.assets.source import open_assets
    from totalcapture.evaluation.sequence_flow import flow_settings_check
    from totalcapture.model.builder.asset_context import AssetContext
    from totalcapture.model.builder.build import build_models
    from totalcapture.model.frank_model import FrankModel
    from totalcapture.studio.sequence import render_sequence
    model = FrankModel.load(build_models(progress=False)["frank"])
    ctx = AssetContext(open_assets())
    if not (seq / "sequence.json").exists():
        render_sequence(model, seq, frames=frames, cameras=cameras, ctx=ctx, progress=True)
    return flow_settings_check(seq, model, ctx, settings, frames=frames, progress=False)


def visible_vertices(cam, meshes: list[np.ndarray], faces: np.ndarray, min_cos: float = 0.3) -> list[np.ndarray]:
    """Per mesh, the vertices `cam` sees: the first hit on the ray from the camera centre is at the
    vertex (within 1 cm), and the surface faces the camera (|cos| of the view angle >= min_cos,
    off the silhouette's rim)."""
    from totalcapture.studio.render import RayCaster
    from totalcapture.studio.scene import SceneMesh
    caster = RayCaster([SceneMesh(f"p{i}", v, faces, 0, (0, 0, 0)) for i, v in enumerate(meshes)])
    out = []
    for v in meshes:
        d = v - cam.centre
        dist = np.linalg.norm(d, axis=1)
        t, _ = caster.cast(cam.centre, (d / dist[:, None]).astype(np.float32))
        normals = vertex_normals(v, faces)
        cos = -(normals * d).sum(axis=1) / dist
        out.append(np.flatnonzero((t >= dist - 0.01) & (cos >= min_cos)))
    return out


def vertex_normals(v: np.ndarray, faces: np.ndarray) -> np.ndarray:
    n = np.cross(v[faces[:, 1]] - v[faces[:, 0]], v[faces[:, 2]] - v[faces[:, 0]])
    out = np.zeros_like(v)
    for k in range(3):
        np.add.at(out, faces[:, k], n)
    return out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-12)


def thin(points: np.ndarray, cell: float) -> np.ndarray:
    """Indices of one point per cell x cell pixel square (the first)."""
    keys = np.floor(points / cell).astype(np.int64)
    _, first = np.unique(keys[:, 0] * 1_000_003 + keys[:, 1], return_index=True)
    return np.sort(first)


def real(folder: Path, pairs: int, settings: dict, cell: float) -> dict:
    from totalcapture.io.calibration import read_calibration
    from totalcapture.model.builder.build import build_models
    from totalcapture.model.frank_model import FrankModel
    from totalcapture.pipeline.fit_capture import CaptureFitOptions, params_from_fit
    from totalcapture.pipeline.run_capture import run_capture
    from totalcapture.tracking.camera_frames import CameraFrames
    from totalcapture.tracking.flow_image import FlowImage
    from totalcapture.tracking.optical_flow import REASONS, measure_flow
    model = FrankModel.load(build_models(progress=False)["frank"])
    calib = folder / "Calib_qualisys.toml"
    cams = read_calibration(calib)
    with tempfile.TemporaryDirectory() as tmp:
        run_capture(model, tmp, calibration=str(calib), detections=str(folder / "pose"), layout="body25b",
                    options=CaptureFitOptions(write_meshes=False, progress=False, resume=False), overlays=0)
        meshes: dict[int, list[np.ndarray]] = {}
        for p in sorted((Path(tmp) / "fits").glob("*.json")):
            d = json.loads(p.read_text())
            x = params_from_fit(model, d)
            if x is not None:
                meshes.setdefault(int(d["frame"]), []).append(model.forward(x))
    tallies = {name: {"points": 0, "kept": 0, "fb": [], "wall": [], "cpu": [],
                      "reasons": np.zeros(len(REASONS), np.int64)} for name in settings}
    thinned = {"points": 0, "kept": 0, "wall": [], "cpu": []}
    agreement: dict[str, list[np.ndarray]] = {name: [] for name in settings}
    decode = []
    prev = None
    with CameraFrames(cams, folder / "videos", frames=pairs + 1, rate=60.0) as reader:
        warnings = reader.report.warnings()
        while reader.position < pairs + 1:
            with CpuClock() as clock:
                fs = reader.read()
            decode.append(clock.wall)
            images = {c: {name: FlowImage(g) for name in list(settings) + ["thinned"]} for c, g in fs.grey.items()}
            t = fs.index - 1
            if prev is not None and t in meshes:
                for cam in cams:
                    if cam.name not in images or cam.name not in prev:
                        continue
                    seen = visible_vertices(cam, meshes[t], model.faces)
                    uv0 = np.concatenate([cam.project(v[s]) for v, s in zip(meshes[t], seen)])
                    results = {}
                    for name, opts in settings.items():
                        with CpuClock() as clock:
                            r = measure_flow(prev[cam.name][name], images[cam.name][name], uv0, opts)
                        tt = tallies[name]
                        tt["points"] += len(uv0)
                        tt["kept"] += int(r.ok.sum())
                        tt["fb"].append(r.fb_error_px[r.ok])
                        tt["wall"].append(clock.wall)
                        tt["cpu"].append(clock.cpu)
                        tt["reasons"] += np.bincount(r.reason, minlength=len(REASONS))
                        results[name] = r
                    ref = results.get("dis_medium")
                    if ref is not None:
                        for name, r in results.items():
                            both = r.ok & ref.ok
                            agreement[name].append(np.linalg.norm(r.targets[both] - ref.targets[both], axis=1))
                    keep = thin(uv0, cell)
                    default = next(iter(settings.values()))
                    with CpuClock() as clock:
                        r = measure_flow(prev[cam.name]["thinned"], images[cam.name]["thinned"], uv0[keep], default)
                    thinned["points"] += len(keep)
                    thinned["kept"] += int(r.ok.sum())
                    thinned["wall"].append(clock.wall)
                    thinned["cpu"].append(clock.cpu)
            prev = images
    out = {"folder": str(folder), "pairs": pairs, "sizes": {c: v.size for c, v in reader.report.views.items()},
           "input_warnings": warnings, "decode_ms_per_frame_4_views": 1e3 * float(np.median(decode)),
           "settings": {}}
    for name, tt in tallies.items():
        fb = np.concatenate(tt["fb"]) if tt["fb"] else np.zeros(0)
        agree = np.concatenate(agreement[name]) if agreement[name] else np.zeros(0)
        out["settings"][name] = {
            "options": vars(settings[name]), "points_per_view": tt["points"] / max(len(tt["wall"]), 1),
            "survival": tt["kept"] / max(tt["points"], 1),
            "fb_median_px": float(np.median(fb)) if fb.size else None,
            "fb_p90_px": float(np.percentile(fb, 90)) if fb.size else None,
            "vs_dis_medium_median_px": float(np.median(agree)) if agree.size else None,
            "vs_dis_medium_p90_px": float(np.percentile(agree, 90)) if agree.size else None,
            "reasons": {k: int(v) for k, v in zip(REASONS, tt["reasons"])},
            "ms_per_view_wall": 1e3 * float(np.median(tt["wall"])), "ms_per_view_cpu": 1e3 * float(np.median(tt["cpu"])),
            "views": len(tt["wall"])}
    out["thinned"] = {"setting": next(iter(settings)), "cell_px": cell,
                      "points_per_view": thinned["points"] / max(len(thinned["wall"]), 1),
                      "survival": thinned["kept"] / max(thinned["points"], 1),
                      "ms_per_view_wall": 1e3 * float(np.median(thinned["wall"])),
                      "ms_per_view_cpu": 1e3 * float(np.median(thinned["cpu"]))}
    return out


def print_table(title: str, rows: dict, keys: list[tuple[str, str, str]]) -> None:
    print(title)
    print("  " + "setting".ljust(24) + "".join(h.rjust(12) for h, _, _ in keys))
    for name, r in rows.items():
        cells = []
        for _, k, fmt in keys:
            v = r.get(k)
            cells.append(("-" if v is None else format(v, fmt)).rjust(12))
        print("  " + name.ljust(24) + "".join(cells))


def main(argv: Optional[list[str]] = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sequence", type=Path, help="rendered sequence folder (rendered there if empty)")
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--cameras", type=int, default=4)
    ap.add_argument("--real", type=Path, default=Path(__file__).resolve().parents[1].parent / "shared/data/real/pose2sim_balancing")
    ap.add_argument("--real-pairs", type=int, default=99)
    ap.add_argument("--no-real", action="store_true")
    ap.add_argument("--cell", type=float, default=5.0, help="thinning cell (px) for the thinned row")
    ap.add_argument("--threads", type=int, default=1, help="OpenCV threads")
    ap.add_argument("--settings", default=",".join(SETTINGS), help="comma-separated names; the first is the default's row")
    ap.add_argument("--out", type=Path, default=Path("bench_flow.json"))
    args = ap.parse_args(argv)
    import cv2
    from totalcapture import OpticalFlowOptions
    cv2.setNumThreads(args.threads)
    names = [s for s in args.settings.split(",") if s]
    unknown = [s for s in names if s not in SETTINGS]
    if unknown:
        raise SystemExit(f"--settings: unknown {', '.join(unknown)} (known: {', '.join(SETTINGS)})")
    settings = {n: OpticalFlowOptions(**SETTINGS[n]) for n in names}
    report = {"command": "PYTHONPATH=python python bench/bench_flow.py "
                         + " ".join(shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv)),
              "opencv_threads": args.threads, "load_average_start": os.getloadavg()}
    cols = [("median px", "median_px", ".3f"), ("p90 px", "p90_px", ".3f"), ("survival", "survival", ".3f"),
            ("ms/view", "ms_per_view_median", ".1f")]
    if args.sequence is not None:
        report["synthetic"] = synthetic(args.sequence, args.frames, args.cameras, settings)
        s = report["synthetic"]
        print_table(f"synthetic {s['size'][0]}x{s['size'][1]}, {s['pairs']} pairs x {len(s['cameras'])} cameras, "
                    f"{s['points'] / (s['pairs'] * len(s['cameras'])):.0f} seen vertices per view, true motion "
                    f"median {s['true_motion_median_px']:.2f} px (p90 {s['true_motion_p90_px']:.2f})",
                    s["settings"], cols)
    if not args.no_real:
        report["real"] = real(args.real, args.real_pairs, settings, args.cell)
        r = report["real"]
        print_table(f"real {args.real.name}, {r['pairs']} pairs x 4 cameras, decode {r['decode_ms_per_frame_4_views']:.0f} "
                    f"ms per frame (4 views)", r["settings"],
                    [("survival", "survival", ".3f"), ("fb med px", "fb_median_px", ".3f"),
                     ("vs DIS med", "vs_dis_medium_median_px", ".3f"), ("pts/view", "points_per_view", ".0f"),
                     ("wall ms", "ms_per_view_wall", ".1f"), ("cpu ms", "ms_per_view_cpu", ".1f")])
        t = r["thinned"]
        print(f"  {t['setting']} thinned to one point per {t['cell_px']:g} px cell: {t['points_per_view']:.0f} points "
              f"per view, survival {t['survival']:.3f}, {t['ms_per_view_wall']:.1f} ms wall / {t['ms_per_view_cpu']:.1f} "
              "ms CPU per view")
        for w in r["input_warnings"]:
            print(f"  input: {w}")
    report["load_average_end"] = os.getloadavg()
    args.out.write_text(json.dumps(report, indent=1, default=lambda v: v.tolist() if hasattr(v, "tolist") else str(v)))
    print(f"load average {report['load_average_start'][0]:.1f} -> {report['load_average_end'][0]:.1f}; wrote {args.out}")


if __name__ == "__main__":
    main()

"""What the reliability checks cost per fit, and how far good data stays from their thresholds.

    python bench/bench_checks.py [--frames 100] [--data ../shared/data/real] [--repeats 20]

Good data: bench_accuracy.py's three synthetic settings and both real captures (pose2sim_balancing
BODY_25B, caliscope_4cam MediaPipe Holistic, triangulated and fitted end to end). For each check
the measure it judges, over every fit: the bones' scale and their disagreement (dispersion), the
spread's scale where bones are too few, stray points (cpp/solver/keypoint_plausibility.h), the
residual in sigmas, the largest identity coefficient and joint-limit excess
(cpp/solver/result_check.h), and for the captures the fit's reprojection against the
triangulation's (pipeline/reprojection.py); and the warnings the fits carry. Cost: the Python
input checks (fitting/input_check.check_keypoints, timed `--repeats` times per frame) plus the
core's plausibility and result checks (timed inside the core: FitResult.checks["check_seconds"]);
both in this thread's CPU time, so other work on the machine does not count.
"""
from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

ALL = ["body25", "hand21_left", "hand21_right", "face70"]
SETTINGS = {"no_noise_all": (ALL, {"body": 0.0, "hands": 0.0, "face": 0.0}, 0.0),
            "body25_noisy": (["body25"], None, 0.1),
            "all_noisy": (ALL, None, 0.1)}


class Stats:
    def __init__(self) -> None:
        self.values: dict[str, list[float]] = {}
        self.input_us: list[float] = []
        self.result_us: list[float] = []

    def add(self, key: str, value) -> None:
        if value is not None and np.isfinite(value):
            self.values.setdefault(key, []).append(float(value))


def judge_input(model, core, keypoints: dict, stats: Stats, repeats: int) -> None:
    """The Python input checks timed; the core's plausibility measures recorded."""
    from totalcapture.fitting.frame_fit import _core_sets
    from totalcapture.fitting.input_check import check_keypoints
    t = time.thread_time()
    for _ in range(repeats):
        checked = check_keypoints(model, keypoints)
    stats.input_us.append((time.thread_time() - t) / repeats * 1e6)
    for name, p in core.keypoint_plausibility(_core_sets(model, checked)).items():
        stats.add(f"scale {name}", p["scale"])
        stats.add(f"dispersion {name}", p["dispersion"])
        stats.add(f"spread scale {name}", p["spread_scale"])
        stats.add(f"stray points {name}", len(p["stray"]))


def judge_result(checks: dict, stats: Stats) -> None:
    """The core's result measures, and its check time (input plausibility and result checks)."""
    stats.result_us.append(checks.get("check_seconds", np.nan) * 1e6)
    for key, v in checks.items():
        if key != "check_seconds":
            stats.add(key.replace("residual_sigmas.", "residual sigmas "), v)


def synthetic(model, core, frames: int, repeats: int) -> dict[str, Stats]:
    from totalcapture.assets.source import open_assets
    from totalcapture.fitting import FitError, FitOptions, fit_frame
    from totalcapture.model.builder.asset_context import AssetContext
    from totalcapture.synthetic.frames import make_frame
    ctx = AssetContext(open_assets())
    out = {}
    for name, (conv, sigma, missing) in SETTINGS.items():
        stats = out[name] = Stats()
        for seed in range(frames):
            f = make_frame(model, seed, conv, sigma_m=sigma, missing=missing, ctx=ctx)
            kp = {c: f.keypoints[c] for c in conv}
            judge_input(model, core, kp, stats, repeats)
            try:
                r = fit_frame(model, kp)
            except FitError:
                stats.add("refused", 1)
                continue
            judge_result(r.checks, stats)
            stats.add("fit warnings", len(r.warnings))
    return out


def capture(model, core, data: Path, repeats: int) -> dict[str, Stats]:
    from totalcapture.fitting import FitOptions
    from totalcapture.io.frame_file import read_frame
    from totalcapture.pipeline.fit_capture import CaptureFitOptions
    from totalcapture.pipeline.run_capture import run_capture
    opts = CaptureFitOptions(fit=FitOptions(), write_meshes=False, progress=False, resume=False)
    runs = {"pose2sim": dict(calibration=data / "pose2sim_balancing/Calib_qualisys.toml",
                             detections=data / "pose2sim_balancing/pose", layout="body25b"),
            "caliscope": dict(calibration=data / "caliscope_4cam/config.toml",
                              detections=data / "caliscope_4cam/recordings/recording_1/HOLISTIC/xy_HOLISTIC.csv")}
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, kw in runs.items():
            stats = out[name] = Stats()
            run = Path(tmp) / name
            s = run_capture(model, run, options=opts, **{k: (str(v) if k != "layout" else v) for k, v in kw.items()})
            stats.add("failed fits", s["failed"])
            for frame_file in sorted((run / "frames").glob("*.json")):
                for p in json.loads(frame_file.read_text())["people"]:
                    stem = f"{frame_file.stem}_p{p['person']}"
                    tri = run / "triangulated" / f"{stem}.json"
                    if tri.exists():
                        kp = {c: a for c, a in read_frame(tri).items() if c in model.keypoint_info}
                        judge_input(model, core, kp, stats, repeats)
                    if p["status"] != "fitted":
                        continue
                    fit = json.loads((run / "fits" / f"{stem}.json").read_text())
                    stats.add("fit warnings", len(fit.get("warnings", [])))
                    judge_result(fit.get("checks", {}), stats)
                    tri_px = [v for v in p.get("triangulation", {}).get("reprojection_median_px", {}).values()]
                    if p.get("reprojection_median_px") is not None and tri_px:
                        stats.add("reprojection fit / triangulation", p["reprojection_median_px"] / np.median(tri_px))
    return out


def report(sources: dict[str, Stats]) -> None:
    from totalcapture import _core
    print("thresholds: see cpp/solver/keypoint_plausibility.h and result_check.h; reprojection "
          "pipeline/reprojection.py")
    all_in, all_core = [], []
    for src, st in sources.items():
        print(f"{src}: Python input checks {np.mean(st.input_us):.1f} us per fit (median {np.median(st.input_us):.1f}), "
              f"core checks {np.nanmean(st.result_us):.1f} us (median {np.nanmedian(st.result_us):.1f}), "
              f"{len(st.input_us)} frames")
        all_in += st.input_us
        all_core += st.result_us
        for key, v in sorted(st.values.items()):
            v = np.asarray(v)
            print(f"    {key:36s} n {len(v):4d}  min {v.min():8.3f}  p50 {np.median(v):8.3f}  p99 "
                  f"{np.percentile(v, 99):8.3f}  max {v.max():8.3f}")
    print(f"all: the checks cost {np.mean(all_in) + np.nanmean(all_core):.1f} us per fit (Python input checks "
          f"{np.mean(all_in):.1f}, core plausibility and result checks {np.nanmean(all_core):.1f})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--data", type=Path, default=Path(__file__).resolve().parents[1].parent / "shared/data/real")
    ap.add_argument("--skip", default="", help="comma-separated: synthetic, capture")
    args = ap.parse_args()
    from totalcapture.fitting.frame_fit import _core_of
    from totalcapture.model.builder.build import build_models
    from totalcapture.model.frank_model import FrankModel
    model = FrankModel.load(build_models(progress=False)["frank"])
    core = _core_of(model)
    skip = set(args.skip.split(","))
    sources = {}
    if "synthetic" not in skip:
        sources.update(synthetic(model, core, args.frames, args.repeats))
    if "capture" not in skip:
        sources.update(capture(model, core, args.data, args.repeats))
    report(sources)


if __name__ == "__main__":
    main()

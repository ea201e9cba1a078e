"""Good data before and after the reliability checks: the same fits, and no new warnings.

    python bench/bench_good_data.py dump OUT.npz [--frames 100] [--data ../shared/data/real]
    python bench/bench_good_data.py compare BEFORE.npz AFTER.npz

`dump` fits bench_accuracy.py's frames in its three settings (same seeds, default options) and
runs both real captures end to end as bench_capture.py does (pose2sim_balancing with BODY_25B,
caliscope_4cam), and stores every fit's parameters with its warnings (the result's, and for the
captures also the frame summaries' and summary.json's). `compare` reports the largest parameter
difference per source over the fits both runs made, fits made by only one, and the warnings
each run gave. Only the public API is used, so an older checkout can make the BEFORE file.
"""
from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np

ALL = ["body25", "hand21_left", "hand21_right", "face70"]
SETTINGS = {"no_noise_all": (ALL, {"body": 0.0, "hands": 0.0, "face": 0.0}, 0.0),
            "body25_noisy": (["body25"], None, 0.1),
            "all_noisy": (ALL, None, 0.1)}


def _accuracy_fits(model, frames: int, params: dict, warnings: dict) -> None:
    from totalcapture.assets.source import open_assets
    from totalcapture.fitting import FitError, fit_frame
    from totalcapture.model.builder.asset_context import AssetContext
    from totalcapture.synthetic.frames import make_frame
    ctx = AssetContext(open_assets())
    for name, (conv, sigma, missing) in SETTINGS.items():
        for seed in range(frames):
            f = make_frame(model, seed, conv, sigma_m=sigma, missing=missing, ctx=ctx)
            key = f"accuracy/{name}/{seed}"
            try:
                r = fit_frame(model, {c: f.keypoints[c] for c in conv})
            except FitError as e:
                warnings[key] = [f"refused: {e}"]
                continue
            params[key] = r.params
            warnings[key] = list(r.warnings)
        print(f"{name}: {frames} frames", flush=True)


def _capture_fits(model, data: Path, params: dict, warnings: dict) -> None:
    from totalcapture.fitting import FitOptions
    from totalcapture.pipeline.fit_capture import CaptureFitOptions
    from totalcapture.pipeline.run_capture import run_capture
    opts = CaptureFitOptions(fit=FitOptions(), write_meshes=False, progress=False, resume=False)
    runs = {"pose2sim": dict(calibration=data / "pose2sim_balancing/Calib_qualisys.toml",
                             detections=data / "pose2sim_balancing/pose", layout="body25b"),
            "caliscope": dict(calibration=data / "caliscope_4cam/config.toml",
                              detections=data / "caliscope_4cam/recordings/recording_1/HOLISTIC/xy_HOLISTIC.csv")}
    with tempfile.TemporaryDirectory() as tmp:
        for name, kw in runs.items():
            out = Path(tmp) / name
            s = run_capture(model, out, options=opts, **{k: (str(v) if k != "layout" else v) for k, v in kw.items()})
            for path in sorted((out / "fits").glob("*.json")):
                d = json.loads(path.read_text())
                key = f"capture/{name}/{path.stem}"
                params[key] = np.concatenate([np.asarray(d["parameters"][b["name"]], dtype=np.float64)
                                              for b in model.blocks])
                warnings[key] = list(d.get("warnings", []))
            for path in sorted((out / "frames").glob("*.json")):
                for p in json.loads(path.read_text())["people"]:
                    key = f"capture/{name}/{path.stem}_p{p['person']}"
                    warnings.setdefault(key, [])
                    warnings[key] += [f"frame summary: {w}" for w in p.get("warnings", [])]
                    if p["status"] != "fitted":
                        warnings[key].append(f"failed: {p.get('reason', '')}")
            run_warnings = [f"{k}: {v}" for k, v in s.items() if "warning" in k and v]
            run_warnings += [f"camera: {c}" for c in s.get("cameras", {}).get("problems", [])]
            warnings[f"capture/{name}/summary"] = run_warnings
            print(f"{name}: {s['fits']} fits, {s['failed']} failed", flush=True)


def dump(args: argparse.Namespace) -> None:
    from totalcapture.model.builder.build import build_models
    from totalcapture.model.frank_model import FrankModel
    model = FrankModel.load(build_models(progress=False)["frank"])
    params: dict[str, np.ndarray] = {}
    warnings: dict[str, list[str]] = {}
    _accuracy_fits(model, args.frames, params, warnings)
    _capture_fits(model, args.data, params, warnings)
    np.savez(args.out, warnings=json.dumps(warnings), **{f"p:{k}": v for k, v in params.items()})
    counts = {k: len(v) for k, v in warnings.items() if v}
    print(f"{len(params)} fits, {sum(counts.values())} warnings in {len(counts)} entries -> {args.out}")


def _load(path: Path) -> tuple[dict, dict]:
    with np.load(path) as z:
        params = {k[2:]: z[k] for k in z.files if k.startswith("p:")}
        warnings = json.loads(str(z["warnings"]))
    return params, warnings


def compare(args: argparse.Namespace) -> None:
    pa, wa = _load(args.before)
    pb, wb = _load(args.after)
    sources: dict[str, list[float]] = {}
    for key in sorted(set(pa) & set(pb)):
        src = key.rsplit("/", 1)[0]
        sources.setdefault(src, []).append(float(np.max(np.abs(pa[key] - pb[key]))))
    for src, diffs in sources.items():
        print(f"{src}: {len(diffs)} fits in both, largest parameter difference {max(diffs):.3g}, "
              f"{sum(d > 1e-9 for d in diffs)} differ by more than 1e-9")
    for name, only in (("before", set(pa) - set(pb)), ("after", set(pb) - set(pa))):
        if only:
            print(f"fits only {name}: {len(only)}: {', '.join(sorted(only)[:10])}")
    for name, w in (("before", wa), ("after", wb)):
        n = sum(len(v) for v in w.values())
        print(f"warnings {name}: {n} in {sum(1 for v in w.values() if v)} entries")
    new = {k: [x for x in wb.get(k, []) if x not in wa.get(k, [])] for k in wb}
    new = {k: v for k, v in new.items() if v}
    print(f"new warnings: {sum(len(v) for v in new.values())}")
    for k, v in list(new.items())[:20]:
        print(f"  {k}: {v}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="command", required=True)
    d = sub.add_parser("dump")
    d.add_argument("out", type=Path)
    d.add_argument("--frames", type=int, default=100)
    d.add_argument("--data", type=Path, default=Path(__file__).resolve().parents[1].parent / "shared/data/real")
    d.set_defaults(func=dump)
    c = sub.add_parser("compare")
    c.add_argument("before", type=Path)
    c.add_argument("after", type=Path)
    c.set_defaults(func=compare)
    args = ap.parse_args()
    args.func(args)


if __name__ == "__main__":
    main()

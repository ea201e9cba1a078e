"""Accuracy of per-frame fitting on synthetic frames, in the three settings of issue 3.

    python bench/bench_accuracy.py [--frames 100]

Settings: (a) no noise, all keypoints; (b) BODY_25 only, 10 mm noise, 10% missing; (c) all
keypoints (BODY_25 + hands + face 70), 10/5/2 mm noise, 10% missing. MPJPE is against the
noiseless keypoints (all of them, the missing ones too), vertex error against the ground-truth
mesh; fixed seeds. With missing keypoints, MPJPE over the observed and over the missing ones is
reported too (a missing chain end, such as a wrist in BODY_25, only the priors can place).
"""
from __future__ import annotations

import argparse
import json

import numpy as np

ALL = ["body25", "hand21_left", "hand21_right", "face70"]
TIPS = [4, 8, 12, 16, 20]
SETTINGS = {   # name -> (conventions, noise sd per group (None: the defaults), missing fraction)
    "no_noise_all": (ALL, {"body": 0.0, "hands": 0.0, "face": 0.0}, 0.0),
    "body25_noisy": (["body25"], None, 0.1),
    "all_noisy": (ALL, None, 0.1),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--settings", default="no_noise_all,body25_noisy,all_noisy",
                    help="comma-separated subset of the settings")
    args = ap.parse_args()
    from totalcapture.assets.source import open_assets
    from totalcapture.fitting import FitError, fit_frame
    from totalcapture.model.builder.asset_context import AssetContext
    from totalcapture.model.builder.build import build_models
    from totalcapture.model.frank_model import FrankModel
    from totalcapture.synthetic.frames import make_frame
    model = FrankModel.load(build_models(progress=False)["frank"])
    ctx = AssetContext(open_assets())
    report = {}
    for name in args.settings.split(","):
        if name not in SETTINGS:
            ap.error(f"--settings: unknown setting {name!r}; known: {', '.join(SETTINGS)}")
        conv, sigma, missing = SETTINGS[name]
        mpjpe, vert, tips, face, ms, refused, warned = [], [], [], [], [], [], []
        seen, unseen = [], []   # per keypoint, over all frames
        for seed in range(args.frames):
            f = make_frame(model, seed, conv, sigma_m=sigma, missing=missing, ctx=ctx)
            try:
                r = fit_frame(model, {c: f.keypoints[c] for c in conv})
            except FitError as e:          # reported, not averaged
                refused.append(f"seed {seed}: {e}")
                continue
            warned += [f"seed {seed}: {w}" for w in r.warnings]
            mpjpe.append(np.mean(np.concatenate([np.linalg.norm(r.keypoints[c] - f.clean[c], axis=1) for c in conv])))
            for c in conv:
                d = np.linalg.norm(r.keypoints[c] - f.clean[c], axis=1)
                gone = ~(np.isfinite(f.keypoints[c]).all(axis=1) & (f.keypoints[c][:, 3] > 0))
                seen.extend(d[~gone])
                unseen.extend(d[gone])
            vert.append(np.linalg.norm(r.vertices - f.vertices, axis=1).mean())
            ms.append(r.seconds * 1e3)
            if "face70" in conv:
                face.append(np.linalg.norm(r.keypoints["face70"] - f.clean["face70"], axis=1).mean())
                tips.append(np.mean([np.linalg.norm(r.keypoints[h][TIPS] - f.clean[h][TIPS], axis=1)
                                     for h in ("hand21_left", "hand21_right")]))
        report[name] = {"frames": args.frames, "mpjpe_mm": float(np.mean(mpjpe) * 1e3),
                        "vertex_mm": float(np.mean(vert) * 1e3), "median_ms": float(np.median(ms)),
                        "refused": refused, "warnings": warned}
        if unseen:
            report[name].update(mpjpe_observed_mm=float(np.mean(seen) * 1e3), mpjpe_missing_mm=float(np.mean(unseen) * 1e3))
        if face:
            report[name].update(fingertips_mm=float(np.mean(tips) * 1e3), face_mm=float(np.mean(face) * 1e3))
        print(name, json.dumps(report[name]), flush=True)
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()

"""How close per-frame fitting comes to the best any per-frame estimator can do on the accuracy
benchmark's frames: the linearised Bayes floor (totalcapture/evaluation/accuracy_floor.py).

    python bench/bench_accuracy_floor.py [--frames 100] [--settings body25_noisy,all_noisy]

For each frame of bench_accuracy.py (same seeds, noise and missing points) the keypoints are
linearised at the truth with the model's analytic Jacobian. The prior is the frame sampler's own
covariance, estimated from its draws (identities standard normal, as the sampler draws them; the
frames' MakeHuman phenotypes project to a whitened PCA, sd 0.7-1.4 per component), and flat for
the root's rotation and translation, which the data pins down. The floor's error is then compared
with fit_frame's (default options) on the same frames: over all keypoints, the observed and the
missing ones.
"""
from __future__ import annotations

import argparse
import json

import numpy as np

from bench_accuracy import SETTINGS


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--settings", default="body25_noisy", help="comma-separated, from bench_accuracy.py's noisy settings")
    ap.add_argument("--vertices", action="store_true", help="also the floor of the vertex error (slower)")
    ap.add_argument("--prior-draws", type=int, default=20000, help="sampler draws for the prior covariance")
    args = ap.parse_args()
    from totalcapture import _core
    from totalcapture.assets.source import open_assets
    from totalcapture.evaluation.accuracy_floor import frame_floor, sampler_covariance, vertex_floor
    from totalcapture.fitting import fit_frame
    from totalcapture.keypoints.groups import group_of
    from totalcapture.model.keypoint_regressors import keypoint_regressors
    from totalcapture.model.builder.asset_context import AssetContext
    from totalcapture.model.builder.build import build_models
    from totalcapture.model.frank_model import FrankModel
    from totalcapture.synthetic.frames import DEFAULT_SIGMA_M, make_frame
    path = build_models(progress=False)["frank"]
    model = FrankModel.load(path)
    core = _core.FrankModel.load(str(path))
    ctx = AssetContext(open_assets())
    regs = keypoint_regressors(model)
    S = sampler_covariance(model, args.prior_draws, seed=12345)
    report = {}
    for name in args.settings.split(","):
        if name not in SETTINGS:
            ap.error(f"--settings: unknown setting {name!r}; known: {', '.join(SETTINGS)}")
        conv, sigma, missing = SETTINGS[name]
        sig = dict(DEFAULT_SIGMA_M if sigma is None else sigma)
        if min(sig[group_of(c)] for c in conv) <= 0:
            ap.error(f"--settings: {name!r} has no noise, so its floor is 0")
        floor, fit, gone, vfloor, vfit = [], [], [], [], []
        for seed in range(args.frames):
            f = make_frame(model, seed, conv, sigma_m=sigma, missing=missing, ctx=ctx)
            e, miss, P = frame_floor(core, regs, S, f.params, {c: f.keypoints[c] for c in conv},
                                     {c: sig[group_of(c)] for c in conv}, seed=seed)
            floor.append(e)
            r = fit_frame(model, {c: f.keypoints[c] for c in conv})
            if args.vertices:
                vfloor.append(vertex_floor(core, f.params, P))
                vfit.append(float(np.linalg.norm(r.vertices - f.vertices, axis=1).mean()))
            fit.append(np.concatenate([np.linalg.norm(r.keypoints[c] - f.clean[c], axis=1) for c in conv]))
            gone.append(miss)
        F, E, M = (np.concatenate(a) for a in (floor, fit, gone))
        row = {"frames": args.frames}
        for what, a in (("floor", F), ("fit", E)):
            row.update({f"{what}_mpjpe_mm": float(a.mean() * 1e3), f"{what}_observed_mm": float(a[~M].mean() * 1e3),
                        f"{what}_missing_mm": float(a[M].mean() * 1e3) if M.any() else None})
        row["fit_over_floor"] = row["fit_mpjpe_mm"] / row["floor_mpjpe_mm"]
        if len(conv) > 1:   # where the gap is: per convention, floor and fit MPJPE
            n = np.cumsum([0] + [len(f.clean[c]) for c in conv])
            Fk, Ek = np.stack(floor), np.stack(fit)
            row["per_convention_mm"] = {c: [float(Fk[:, n[i]:n[i + 1]].mean() * 1e3), float(Ek[:, n[i]:n[i + 1]].mean() * 1e3)]
                                        for i, c in enumerate(conv)}
        if vfloor:
            row.update(floor_vertex_mm=float(np.mean(vfloor) * 1e3), fit_vertex_mm=float(np.mean(vfit) * 1e3))
        report[name] = row
        print(name, json.dumps(row), flush=True)
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()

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

FLAT_VARIANCE = 1e2    # rad^2 and m^2: no prior on the root


def prior_covariance(model, draws: int, seed: int) -> np.ndarray:
    from totalcapture.synthetic.frames import FRAME_SAMPLER
    from totalcapture.synthetic.pose_sampler import sample_params
    rng = np.random.default_rng(seed)
    X = np.stack([sample_params(model, rng, FRAME_SAMPLER) for _ in range(draws)])
    S = np.cov(X, rowvar=False)
    bp, tr = model.block("body_pose"), model.block("translation")
    for idx in (np.arange(bp.start, bp.start + 3), np.arange(tr.start, tr.stop)):
        S[idx, :] = 0.0
        S[:, idx] = 0.0
        S[idx, idx] = FLAT_VARIANCE
    return S


def vertex_floor(core, params: np.ndarray, posterior: np.ndarray, chunk: int = 2000) -> float:
    """Mean expected vertex error over the unified mesh, in chunks of vertices (their Jacobian is
    (n, 3, P))."""
    from totalcapture.evaluation.accuracy_floor import expected_point_errors, point_error_covariances
    n = core.num_unified
    err = [expected_point_errors(point_error_covariances(core.forward_with_jacobian(params, np.arange(s, min(s + chunk, n)))[1], posterior))
           for s in range(0, n, chunk)]
    return float(np.concatenate(err).mean())


def keypoint_jacobian(core, regs: dict, conv: list[str], params: np.ndarray) -> np.ndarray:
    """(3K, P) d keypoints / d params over the conventions in order, from the model's analytic
    vertex Jacobian and the keypoint regressors."""
    ids = np.unique(np.concatenate([regs[c][1] for c in conv]))
    _, dv = core.forward_with_jacobian(params, ids)          # (n, 3, P)
    rows = []
    for c in conv:
        indptr, vid, w = regs[c]
        local = np.searchsorted(ids, vid)
        for k in range(len(indptr) - 1):
            s = slice(indptr[k], indptr[k + 1])
            rows.append(np.einsum("v,vap->ap", w[s], dv[local[s]]))
    return np.concatenate(rows, axis=0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--settings", default="body25_noisy", help="comma-separated, from bench_accuracy.py's noisy settings")
    ap.add_argument("--vertices", action="store_true", help="also the floor of the vertex error (slower)")
    ap.add_argument("--prior-draws", type=int, default=20000, help="sampler draws for the prior covariance")
    args = ap.parse_args()
    from totalcapture import _core
    from totalcapture.assets.source import open_assets
    from totalcapture.evaluation.accuracy_floor import expected_point_errors, point_error_covariances, posterior_covariance
    from totalcapture.fitting import fit_frame
    from totalcapture.fitting.model_keypoints import group_of, keypoint_regressors
    from totalcapture.model.builder.asset_context import AssetContext
    from totalcapture.model.builder.build import build_models
    from totalcapture.model.frank_model import FrankModel
    from totalcapture.synthetic.frames import DEFAULT_SIGMA_M, make_frame
    path = build_models(progress=False)["frank"]
    model = FrankModel.load(path)
    core = _core.FrankModel.load(str(path))
    ctx = AssetContext(open_assets())
    regs = keypoint_regressors(model)
    S = prior_covariance(model, args.prior_draws, seed=12345)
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
            J = keypoint_jacobian(core, regs, conv, f.params)
            miss = np.concatenate([~(np.isfinite(f.keypoints[c]).all(axis=1) & (f.keypoints[c][:, 3] > 0)) for c in conv])
            sd = np.concatenate([np.full(3 * len(f.clean[c]), sig[group_of(c)]) for c in conv])
            seen = np.repeat(~miss, 3)
            P = posterior_covariance(J[seen], S, sd[seen])
            floor.append(expected_point_errors(point_error_covariances(J, P), seed=seed))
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

"""Benchmark: fitting the stitched model to synthetic frames (single thread).

    python bench/bench_fit.py [--frames 10]

Cold start: each frame fitted from the rest pose (all keypoints: BODY_25, both hands, face 70,
noise 10/5/2 mm, 10% missing). Warm start: the next frame of a short sequence (the same person,
pose moved by ~2 degrees per joint, 2 cm) fitted from the previous frame's result.
Prints medians and the accuracy of the same runs (and, warm, how much the fitted expression
jitters although the true one did not change), and where the time of the last stage goes
(per LM iteration: Ceres' residual, Jacobian and linear-solver seconds) next to what a fit spends
outside its stages (setup). fit_frame poses the whole mesh only when result.vertices is first
read; "*_with_mesh" adds that (tracking that keeps parameters and keypoints skips it).
"machine_reference_ms" is one whole-mesh C++ forward at the frames' true parameters, timed
between the fits: the machine's speed in the same spell, so runs on a slow spell can be told
apart ("*_over_reference": the fits in units of it).
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np

ALL = ["body25", "hand21_left", "hand21_right", "face70"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=10)
    args = ap.parse_args()
    from totalcapture.assets.source import open_assets
    from totalcapture.fitting import FitOptions, fit_frame
    from totalcapture.model.keypoint_regressors import keypoint_regressors, regress
    from totalcapture.model.builder.asset_context import AssetContext
    from totalcapture.model.builder.build import build_models
    from totalcapture.model.frank_model import FrankModel
    from totalcapture.synthetic.frames import make_frame
    model = FrankModel.load(build_models(progress=False)["frank"])
    ctx = AssetContext(open_assets())
    regs = keypoint_regressors(model)
    cold, warm, cold_mesh, mesh, mpjpe_cold, mpjpe_warm, iters, jitter = [], [], [], [], [], [], [], []
    split = {"cold": [], "warm": []}   # per fit: (residual, jacobian, linear) per final-stage iteration, outside
    reference = []   # the machine's speed in the same spell: one whole-mesh C++ forward (the core of issue 2)

    def account(kind, result, seconds):
        # Cold: the final stage. Warm: every stage it ran (widened losses, then the finish).
        stages = result.stages[-1:] if kind == "cold" else [st for st in result.stages if not st["skipped"]]
        n = max(1, sum(st["iterations"] for st in stages))
        split[kind].append([sum(st[k] for st in stages) / n for k in ("residual_seconds", "jacobian_seconds",
                                                                     "linear_solver_seconds")] +
                           [n, seconds - sum(st["seconds"] for st in result.stages)])
    for seed in range(args.frames):
        f = make_frame(model, seed, ALL, missing=0.1, ctx=ctx)
        t = time.perf_counter()
        r = fit_frame(model, {c: f.keypoints[c] for c in ALL})
        cold.append(time.perf_counter() - t)
        t = time.perf_counter()
        r.vertices  # posed on first use: a new identity's whole-mesh blend
        cold_mesh.append(time.perf_counter() - t)
        account("cold", r, cold[-1])
        iters.append(sum(r.iterations.values()))
        mpjpe_cold.append(np.mean(np.concatenate([np.linalg.norm(r.keypoints[c] - f.clean[c], axis=1) for c in ALL])))
        # The next frame of a sequence: small motion, same person.
        rng = np.random.default_rng(1000 + seed)
        x = f.params.copy()
        for b in model.blocks:
            if b["name"].endswith("pose"):
                x[model.block(b["name"])] += rng.normal(scale=np.radians(2), size=b["size"])
        x[model.block("translation")] += [0.02, 0.0, 0.0]
        v = model.forward(x)
        kp = {}
        for c in ALL:
            clean = regress(regs[c], v)
            sigma = {"body25": 0.01, "face70": 0.002}.get(c, 0.005)
            kp[c] = np.concatenate([clean + rng.normal(scale=sigma, size=clean.shape), np.ones((len(clean), 1))], axis=1)
        t = time.perf_counter()
        r2 = fit_frame(model, kp, FitOptions(warm_start=True), initial=r.params)
        warm.append(time.perf_counter() - t)
        t = time.perf_counter()
        r2.vertices  # posed on first use
        mesh.append(time.perf_counter() - t)
        account("warm", r2, warm[-1])
        vv = model.forward(r2.params)
        mpjpe_warm.append(np.mean(np.concatenate([np.linalg.norm(regress(regs[c], vv) - regress(regs[c], v), axis=1)
                                                  for c in ALL])))
        # Tracking quality: the true expression did not change, so any change of the fitted one
        # is jitter; measured on the mesh (the previous fit with only its expression replaced).
        e = model.block("expression")
        moved = r.params.copy()
        moved[e] = r2.params[e]
        jitter.append((np.abs(r2.params[e] - r.params[e]).max(),
                       np.linalg.norm(model.forward(moved) - model.forward(r.params), axis=1).max()))
        core = model._core_model            # the C++ model fit_frame loaded
        for _ in range(30):
            t = time.perf_counter()
            core.forward(f.params)
            reference.append(time.perf_counter() - t)
    print(json.dumps({
        "frames": args.frames, "cold_median_ms": float(np.median(cold) * 1e3),
        "cold_with_mesh_median_ms": float(np.median(np.add(cold, cold_mesh)) * 1e3),
        "warm_median_ms": float(np.median(warm) * 1e3),
        "warm_with_mesh_median_ms": float(np.median(np.add(warm, mesh)) * 1e3),
        "cold_iterations_median": float(np.median(iters)),
        "machine_reference_ms": float(np.median(reference) * 1e3),
        "cold_over_reference": float(np.median(cold) / np.median(reference)),
        "warm_over_reference": float(np.median(warm) / np.median(reference)),
        "cold_mpjpe_mm": float(np.mean(mpjpe_cold) * 1e3), "warm_mpjpe_mm": float(np.mean(mpjpe_warm) * 1e3),
        "warm_expression_jitter": {"max_coefficient_change": float(np.mean([a for a, _ in jitter])),
                                   "max_face_vertex_change_mm": float(np.mean([b for _, b in jitter]) * 1e3)},
        **{f"{kind}_{'final_stage' if kind == 'cold' else 'stages'}": dict(zip(
            ["residual_ms_per_iteration", "jacobian_ms_per_iteration", "linear_solver_ms_per_iteration",
             "iterations", "outside_stages_ms"],
            [float(v) for v in np.median(np.array(rows), axis=0) * np.array([1e3, 1e3, 1e3, 1, 1e3])]))
           for kind, rows in split.items()},
    }, indent=1))


if __name__ == "__main__":
    main()

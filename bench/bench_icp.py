"""Benchmark: ICP on one frame from a 100k-point cloud, keypoints already fitted (issue 5).

    python bench/bench_icp.py [--frames 5] [--points 100000] [--threads 1]

Synthetic studio captures (10 depth sensors, clothes, clutter, sensor noise). For each frame the
keypoint fit runs first; the timed part is fit_frame(..., initial=<keypoint fit>, warm start,
cloud=<cloud subsampled to --points>), whose report splits kd-tree build, correspondence search
(queries, on-demand normals, rejection) and the LM solves. Also the 10-million-point case: peak
memory (ru_maxrss) of subsampling and fitting such a cloud.
"""
from __future__ import annotations

import argparse
import json
import resource
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=5)
    ap.add_argument("--points", type=int, default=100_000)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--big", type=int, default=10_000_000, help="points of the memory test (0: skip)")
    ap.add_argument("--memory-only", type=int, metavar="N", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.memory_only:
        memory_only(args.memory_only, args.threads)
        return
    from totalcapture.assets.source import open_assets
    from totalcapture.fitting import FitOptions, IcpOptions, fit_frame
    from totalcapture.model.builder.asset_context import AssetContext
    from totalcapture.model.builder.build import build_models
    from totalcapture.model.frank_model import FrankModel
    from totalcapture.studio.capture import CaptureOptions, Studio
    from totalcapture.studio.ground_truth import make_person
    model = FrankModel.load(build_models(progress=False)["frank"])
    ctx = AssetContext(open_assets())
    studio = Studio.default()
    sig = {"body25": 0.01, "face70": 0.002}
    conv = ["body25", "hand21_left", "hand21_right", "face70"]
    rows = []
    for seed in range(args.frames):
        person = make_person(model, ctx, seed)
        cap = studio.capture(person, seed, CaptureOptions(colour_images=False, depth_colour=False))
        rng = np.random.default_rng(seed)
        kp = {c: np.concatenate([person.keypoints[c] + rng.normal(scale=sig.get(c, 0.005), size=person.keypoints[c].shape),
                                 np.ones((len(person.keypoints[c]), 1))], axis=1) for c in conv}
        base = fit_frame(model, kp, FitOptions(num_threads=args.threads))
        opts = FitOptions(num_threads=args.threads, warm_start=True, icp=IcpOptions(max_cloud_points=args.points))
        t = time.perf_counter()
        r = fit_frame(model, kp, opts, initial=base.params, cloud=cap.merged)
        total = time.perf_counter() - t
        ic = r.icp
        rows.append({"total_ms": total * 1e3, "kd_tree_ms": ic["kd_tree_seconds"] * 1e3,
                     "search_ms": ic["query_seconds"] * 1e3, "solve_ms": ic["solve_seconds"] * 1e3,
                     "icp_ms": (ic["kd_tree_seconds"] + ic["query_seconds"] + ic["solve_seconds"]) * 1e3,
                     "pairs": ic["searches"][-1]["pairs"], "normals": ic["normals_computed"],
                     "iterations": sum(s["iterations"] for s in ic["searches"])})
        print(json.dumps(rows[-1]), flush=True)
    med = {k: float(np.median([r[k] for r in rows])) for k in rows[0]}
    print("median", json.dumps(med, indent=1))
    if args.big:
        # A fresh process, so that its peak memory is the big cloud's alone.
        import subprocess
        import sys
        out = subprocess.run([sys.executable, __file__, "--memory-only", str(args.big), "--threads", str(args.threads)],
                             capture_output=True, text=True, check=True)
        print(out.stdout.strip())


def memory_only(points: int, threads: int) -> None:
    """Fit a frame with a `points`-point cloud (the person's surface, jittered) and print the
    process's peak memory."""
    import trimesh
    from totalcapture.fitting import FitOptions, fit_frame
    from totalcapture.model.builder.build import build_models
    from totalcapture.model.frank_model import FrankModel
    from totalcapture.pointcloud.cloud import PointCloud
    from totalcapture.synthetic.frames import make_frame
    model = FrankModel.load(build_models(progress=False)["frank"])
    conv = ["body25", "hand21_left", "hand21_right", "face70"]
    f = make_frame(model, 0, conv)
    mesh = trimesh.Trimesh(f.vertices, model.faces, process=False)
    base_rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    chunks = [trimesh.sample.sample_surface(mesh, 1_000_000, seed=k)[0] for k in range(points // 1_000_000)]
    big = np.concatenate(chunks)
    del chunks
    big += np.random.default_rng(0).normal(scale=0.003, size=big.shape)
    t = time.perf_counter()
    r = fit_frame(model, {c: f.keypoints[c] for c in conv}, FitOptions(num_threads=threads), cloud=PointCloud(points=big, source="big"))
    print(json.dumps({"big_points": len(big), "seconds": time.perf_counter() - t, "cloud_mb": big.nbytes / 2**20,
                      "peak_rss_mb_before_cloud": base_rss,
                      "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                      "icp_applied": bool(r.icp and r.icp["applied"]), "warnings": r.warnings}, indent=1))

if __name__ == "__main__":
    main()

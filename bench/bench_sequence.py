"""Rendered sequences (studio.sequence): render speed, size on disk, and optical flow against the
true motion of the vertices each camera sees.

    PYTHONPATH=python python bench/bench_sequence.py --out OUT_DIR [--frames 30] [--cameras 4]
        [--size 640x480] [--seed 0] [--flow-pairs 10]

Renders a fresh sequence into OUT_DIR/seq (keeping the image folders, to measure them too) and
reports: seconds per frame to pose the person (true skin, garments), seconds per camera-frame to
ray cast and shade, seconds per frame for the detections, the bytes per frame of the videos,
images, detections and ground truth (and what 300 frames come to); then DIS (dense, OpenCV's
medium preset) and pyramidal Lucas-Kanade (at the vertices) on the videos over the first
--flow-pairs frame pairs against the true vertex motion (evaluation.sequence_flow). Writes
OUT_DIR/bench_sequence.json. Time it alone on the machine: renders use one core.
"""
from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from pathlib import Path
from typing import Optional


def _bytes(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file()) if path.is_dir() else \
        (path.stat().st_size if path.exists() else 0)


def main(argv: Optional[list[str]] = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--cameras", type=int, default=4)
    ap.add_argument("--size", default="640x480")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--flow-pairs", type=int, default=10)
    args = ap.parse_args(argv)
    w, h = (int(v) for v in args.size.lower().split("x"))
    from totalcapture.assets.source import open_assets
    from totalcapture.evaluation.sequence_flow import sequence_flow_check
    from totalcapture.model.builder.asset_context import AssetContext
    from totalcapture.model.builder.build import build_models
    from totalcapture.model.frank_model import FrankModel
    from totalcapture.studio.sequence import SequenceOptions, render_sequence
    model = FrankModel.load(build_models(progress=False)["frank"])
    ctx = AssetContext(open_assets())
    seq = args.out / "seq"
    t0 = time.perf_counter()
    r = render_sequence(model, seq, frames=args.frames, cameras=args.cameras, seed=args.seed, size=(w, h),
                        options=SequenceOptions(keep_images=True), ctx=ctx, progress=True, restart=True)
    total = time.perf_counter() - t0
    if not r.frames_rendered:
        raise SystemExit(f"{seq}: already rendered; remove it to time a render")
    sizes = {k: _bytes(seq / k) for k in ("videos", "images", "pose", "ground_truth.npz")}
    per_frame = {k: v / args.frames for k, v in sizes.items()}
    pairs = [(t, t + 1) for t in range(min(args.flow_pairs, args.frames - 1))]
    flow = sequence_flow_check(seq, model, ctx, pairs=pairs, methods=("dis", "lk"))
    report = {"command": "PYTHONPATH=python python bench/bench_sequence.py "
                         + " ".join(shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv)),
              "frames": args.frames, "cameras": args.cameras, "size": [w, h], "seconds_total": total,
              "timings": r.timings, "bytes": sizes, "bytes_per_frame": per_frame,
              "megabytes_for_300_frames": {k: v * 300 / 1e6 for k, v in per_frame.items()}, "flow": flow}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "bench_sequence.json").write_text(json.dumps(report, indent=1))
    t = r.timings
    print(f"{args.frames} frames x {args.cameras} cameras at {w}x{h}: {total:.0f} s in all "
          f"(person {t['person_s']:.1f} s, motion {t['motion_s']:.1f} s, room {t['background_s']:.1f} s once)")
    print(f"per frame: pose {t['pose_s_per_frame']:.3f} s (CPU {t['pose_cpu_s_per_frame']:.3f}), detections "
          f"{t['detections_s_per_frame']:.3f} s; per camera-frame: render {t['render_s_per_camera_frame']:.3f} s "
          f"(CPU {t['render_cpu_s_per_camera_frame']:.3f})")
    print("MB for 300 frames: " + ", ".join(f"{k} {v:.1f}" for k, v in report["megabytes_for_300_frames"].items()))
    print(f"flow on the videos, {flow['points']} vertex motions over {flow['pairs']} pairs x {len(flow['cameras'])} "
          f"cameras, true motion median {flow['true_motion_median_px']:.2f} px (p90 {flow['true_motion_p90_px']:.2f}):")
    for m in ("dis", "lk"):
        f = flow[m]
        print(f"  {m}: error median {f['median_px']:.2f} px, mean {f['mean_px']:.2f}, p90 {f['p90_px']:.2f}, "
              f"lost {f['lost']}, {f['seconds_per_image_pair'] * 1e3:.0f} ms per image pair")


if __name__ == "__main__":
    main()

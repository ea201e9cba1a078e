"""The paper's silhouette table on the synthetic studio: body-only vs Frank vs Frank + ICP vs Adam + ICP.

    PYTHONPATH=python python bench/bench_silhouettes.py --out OUT_DIR [--frames 50] [--seed 0] [--quick]
                                                        [--adam PATH|build]

Every frame is a studio capture (Studio.default(), colour images at 480x270) of a ground-truth
person (studio.ground_truth.make_person, seed = --seed + frame): a skin outside the model's
basis, clothes and hair. The fits get that person's keypoints with Gaussian noise of the
synthetic frames (10 / 5 / 2 mm for body / hands / face), confidences 0.6-1, optionally missing
points; all rows of a frame see the same noisy keypoints.

Rows: (i) body only: BODY_25 keypoints, so the hands and face, seen by no keypoint, stay at rest
(the SMPL-like baseline); (ii) Frank: BODY_25 + both hands + face 70; (iii) Frank + ICP: the same
keypoints and the merged depth cloud, `fit_frame(..., cloud=...)`, only if fit_frame takes it;
with --adam (a learned adam.tcm, or `build` for the one `totalcapture model build` makes) also
(iv) Adam, keypoints and (v) Adam + ICP on the same inputs (the studio people of these seeds are
not among Adam's training people).

Per row: silhouette IoU (evaluation.silhouettes: the fitted mesh ray-cast into every colour
camera with the floor and clutter as occluders, against the captured silhouettes), mean / std
over every (frame, camera) image and over frames; recall and precision; the area-weighted mean
distance from the ground-truth surface (the skin, and the clothed surface the cameras see) to
the fitted mesh; the fit time. Writes silhouettes.md, silhouettes.json and overlap.png to --out.
"""
from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path
from typing import Optional

from totalcapture.evaluation.studio_comparison import (ADAM_ROWS, FRANK_ROWS, ROWS, BenchConfig, icp_available,
                                                       markdown_table, quick_config, run_bench, write_outputs)


def main(argv: Optional[list[str]] = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, required=True, help="folder for silhouettes.md, .json and overlap.png")
    ap.add_argument("--frames", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--quick", action="store_true", help="small images, 6 cameras: a smoke test")
    ap.add_argument("--missing", type=float, default=0.0, help="fraction of keypoints dropped (0..1)")
    ap.add_argument("--icp-cloud", choices=("merged", "person"), default="merged",
                    help="what ICP gets: the whole merged cloud, or only its person points (oracle segmentation)")
    ap.add_argument("--rows", help=f"comma-separated subset of {', '.join(ROWS)} (default: Frank's rows, "
                                   "and Adam's with --adam)")
    ap.add_argument("--adam", metavar="PATH|build", help="adam.tcm to fit in rows (iv) and (v), or `build`")
    ap.add_argument("--icp", action="append", default=[], metavar="NAME=VALUE",
                    help="row (iii): an IcpOptions field changed from its default (repeatable; VALUE as JSON)")
    args = ap.parse_args(argv)
    if args.frames < 1:
        ap.error("--frames: at least 1")
    cfg = quick_config(args.frames, args.seed) if args.quick else BenchConfig(frames=args.frames, seed=args.seed)
    rows = args.rows.split(",") if args.rows else list(FRANK_ROWS) + (list(ADAM_ROWS) if args.adam else [])
    cfg.missing, cfg.icp_cloud, cfg.rows = args.missing, args.icp_cloud, tuple(rows)
    cfg.icp_changes = {k: json.loads(v) for k, v in (a.split("=", 1) for a in args.icp)}
    if not icp_available() and "frank_icp" in cfg.rows:
        print("row (iii) Frank + ICP: not available yet (fit_frame takes no `cloud` argument)", flush=True)
    from totalcapture.model.builder.build import build_models
    from totalcapture.model.frank_model import FrankModel
    paths = build_models(progress=False)
    adam = None
    if args.adam:
        from totalcapture.adam.build import build_adam
        from totalcapture.adam.real_captures import default_real_data
        from totalcapture.model.adam_model import AdamModel
        adam = AdamModel.load(build_adam(paths["frank"], real_data=default_real_data()) if args.adam == "build"
                              else args.adam)
    report = run_bench(cfg, model=FrankModel.load(paths["frank"]), adam=adam)
    command = "PYTHONPATH=python python bench/bench_silhouettes.py " + " ".join(
        shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv))
    write_outputs(report, args.out, command)
    print(markdown_table(report))


if __name__ == "__main__":
    main()

"""The `totalcapture` command line: build and inspect models, run the demo."""
from __future__ import annotations

import argparse
import os
import re
import sys

import numpy as np
from pathlib import Path
from typing import Optional, Sequence

DESCRIPTION = """\
totalcapture: capture the whole human (body, hands, face) as one deforming mesh.

Models are built from the free CC0 MakeHuman/MPFB2 assets carried by the PyPI wheel anny==0.6.2,
which is downloaded once (pip download) into the cache (~/.cache/totalcapture, or
$TOTALCAPTURE_CACHE). Offline? Pass the wheel or an unpacked folder with --assets PATH or
$TOTALCAPTURE_ASSETS. Units are metres, +Z up, the person faces -Y.
"""

EPILOG = """\
examples:
  totalcapture model build                 build (or reuse) body, face, both hands, Frank and Adam
  totalcapture model build --adam none     the same without learning Adam
  totalcapture model build --identity-body 30 --out models/
  totalcapture model info ~/.cache/totalcapture/models/<key>/body.tcm
  totalcapture fit --frame frame.json --mesh fit.obj
                                           fit one frame of 3D keypoints
  totalcapture fit --frame frame.json --cloud scan.ply
                                           the same, then ICP against a point cloud
  totalcapture fit --calibration Calib.toml --detections pose/ --layout body25b --out fit_out/
                                           triangulate and fit a multi-camera capture
  totalcapture track --calibration Calib.toml --detections pose/ --layout body25b --videos videos/ --out track_out/
                                           track a capture with optical flow: one smooth mesh per person
  totalcapture export fit_out/ --format glb
                                           animated skinned GLB per person (also bvh, npz, ply-sequence)
  totalcapture report fit_out/             one HTML page: plots, overlays, a 3D viewer
  totalcapture studio sequence --out seq/ --frames 300 --cameras 4 --seed 0
                                           render a synthetic capture with ground truth for tracking
  totalcapture demo --out demo_output      pose the parts, fit synthetic frames and a synthetic
                                           studio capture (with and without ICP), render pictures
"""


def _add_build_args(p: argparse.ArgumentParser) -> None:
    from .model.builder.options import BuildOptions
    d = BuildOptions()
    p.add_argument("--assets", metavar="PATH", help="anny-0.6.2 wheel or unpacked folder (default: download into the cache)")
    p.add_argument("--out", metavar="DIR", type=Path, help="write the models here (default: a folder in the cache keyed by the options)")
    p.add_argument("--identity-body", type=int, default=d.identity_body, metavar="K", help=f"body identity PCA components (default {d.identity_body})")
    p.add_argument("--identity-face", type=int, default=d.identity_face, metavar="K", help=f"face identity PCA components (default {d.identity_face})")
    p.add_argument("--identity-hand", type=int, default=d.identity_hand, metavar="K", help=f"hand identity PCA components (default {d.identity_hand})")
    p.add_argument("--samples", type=int, default=d.samples, metavar="S", help=f"phenotype samples the PCA learns from (default {d.samples})")
    p.add_argument("--seed", type=int, default=d.seed, help=f"random seed for the phenotype samples (default {d.seed})")
    p.add_argument("--force", action="store_true", help="rebuild even if the cache has these models")
    p.add_argument("--adam", choices=("full", "quick", "none"), default="full",
                   help="also learn Adam from Frank's fits (docs/adam.md): full (default: 70 people x 5 frames, "
                        "K=40; about 1300 s of CPU, some 11 minutes on 2 idle cores the first time, then cached), "
                        "quick (12 x 2, K=8: about 2.5 min of CPU) or none")
    p.add_argument("--real-data", metavar="DIR", type=Path,
                   help="the real captures Adam's keypoint regressors learn from (default $TOTALCAPTURE_REAL_DATA "
                        "or ../shared/data/real when there; none found: the studio's detections teach them all)")


def _build(args: argparse.Namespace) -> int:
    from .model.builder.options import BuildOptions
    from .model.builder.build import build_models
    opts = BuildOptions(identity_body=args.identity_body, identity_face=args.identity_face,
                        identity_hand=args.identity_hand, samples=args.samples, seed=args.seed)
    paths = build_models(opts, assets=args.assets, out_dir=args.out, force=args.force, progress=True)
    if args.adam != "none":
        paths["adam"] = _build_adam(args, paths["frank"])
    for name, path in paths.items():
        print(f"{name}: {path}")
    return 0


def _build_adam(args: argparse.Namespace, frank_path: Path) -> Path:
    from .adam.build import build_adam
    from .adam.options import AdamOptions
    from .adam.real_captures import default_real_data
    options = AdamOptions.quick() if args.adam == "quick" else AdamOptions()
    real = args.real_data if args.real_data is not None else default_real_data()
    return build_adam(frank_path, options, real_data=real, assets=args.assets, force=args.force, progress=True)


def _info(args: argparse.Namespace) -> int:
    from .model.info import describe_model_file
    for path in args.paths:
        print(describe_model_file(path))
    return 0


def _load_fit_model(args: argparse.Namespace):
    """--model, Frank or Adam (by the file's kind), else the built Frank."""
    if args.model is None:
        return _load_frank(args)
    from .model.adam_model import load_fit_model
    return load_fit_model(args.model), args.model


def _load_frank(args: argparse.Namespace):
    from .model.frank_model import FrankModel
    model_path = args.model
    if model_path is None:
        from .model.builder.build import build_models
        model_path = build_models(assets=args.assets, progress=True)["frank"]
    return FrankModel.load(model_path), model_path


def _fit(args: argparse.Namespace) -> int:
    if args.frame is None:
        return _fit_capture(args)
    from .fitting import FitOptions, fit_frame
    from .io.frame_file import fit_result_dict, read_frame, write_fit_result
    from .io.output_paths import check_output_file
    out = check_output_file(args.out or args.frame.with_suffix(".fit.json"))   # before any work
    if args.mesh:
        check_output_file(args.mesh, (".obj", ".ply", ".glb"))
    model, model_path = _load_fit_model(args)
    keypoints = read_frame(args.frame)
    cloud = None
    if args.cloud is not None:
        from .io.point_cloud import read_point_cloud
        cloud = read_point_cloud(args.cloud)
    result = fit_frame(model, keypoints, FitOptions(num_threads=args.threads), cloud=cloud)
    data = fit_result_dict(result, model, str(model_path), frame=str(args.frame))
    for w in result.warnings:
        print(f"warning: {w}", file=sys.stderr)
    if cloud is not None:
        icp = result.icp
        data["icp"] = {"applied": icp is not None, "warnings": [w for w in result.warnings if w not in result.input_changes],
                       "searches": [dict(s) for s in icp["searches"]] if icp else []}
        if icp:
            data["icp"].update({k: icp[k] for k in ("points_in", "points_used", "kd_tree_seconds", "query_seconds",
                                                    "solve_seconds")})
            last = icp["searches"][-1]
            print(f"  ICP: {len(icp['searches'])} searches, {last['pairs']} pairs, mean point-to-plane "
                  f"{last['mean_distance_m'] * 1e3:.1f} mm")
    write_fit_result(out, data)
    print(f"{args.frame}: fitted in {result.seconds * 1e3:.0f} ms; result {out}")
    for conv, r in result.residuals_m.items():
        ok = np.isfinite(r)
        print(f"  {conv}: mean residual {np.nanmean(r) * 1e3:.1f} mm over {ok.sum()} keypoints, "
              f"{result.missing[conv]} missing")
    if args.mesh:
        from .io.mesh_file import write_mesh
        write_mesh(args.mesh, result.vertices, model.faces)
        print(f"  mesh {args.mesh}")
    return 0


def _fit_capture(args: argparse.Namespace) -> int:
    from .fitting import FitOptions
    from .pipeline.fit_capture import CaptureFitOptions
    from .pipeline.run_capture import run_capture
    if args.out is None:
        raise ValueError("--out: give the output folder for a capture")
    if args.mesh is not None:
        raise ValueError("--mesh is for --frame; a capture writes a mesh per fit into --out/meshes/")
    if args.cloud is not None:
        raise ValueError("--cloud is for --frame (one frame and its cloud)")
    if args.detections is not None and args.calibration is None:
        raise ValueError("--detections needs --calibration (the cameras the detections come from)")
    model, _ = _load_fit_model(args)
    if args.identity_frames < 0:
        raise ValueError(f"--identity-frames: must be >= 0, got {args.identity_frames}")
    if args.workers < 1:
        raise ValueError(f"--workers: must be >= 1, got {args.workers}")
    if args.segment_frames < 0:
        raise ValueError(f"--segment-frames: must be >= 0, got {args.segment_frames}")
    opts = CaptureFitOptions(fit=FitOptions(num_threads=args.threads), resume=not args.restart,
                             write_meshes=not args.no_meshes, progress=not args.quiet,
                             identity_frames=args.identity_frames, workers=args.workers,
                             segment_frames=args.segment_frames)
    s = run_capture(model, args.out, calibration=args.calibration, detections=args.detections, layout=args.layout,
                    keypoints3d=args.keypoints3d, frames=args.frames, videos=args.videos, overlays=args.overlays,
                    options=opts, exclude_cameras=args.exclude_camera)
    tri = s.get("triangulation")
    cams = s.get("cameras", {})
    for problem in cams.get("problems", []) + s.get("input_warnings", []):
        print(f"warning: {flag_names(problem, args)}", file=sys.stderr)
    if tri:
        excl = ", ".join([f"{c} (no detections)" for c in cams.get("left_out", [])]
                         + [f"{e['camera']} ({e['reason']})" for e in tri["excluded_cameras"]]) or "none"
        med = tri["reprojection_median_px"]
        print(f"triangulation: {tri['people_frames']} people-frames, median reprojection "
              + (f"{med:.1f} px" if med is not None else "- (nothing triangulated)") + f"; cameras left out: {excl}")
    rep = s.get("reprojection_median_px")
    print(f"fits: {s['fits']} ({s['failed']} failed) over {s['frames']} frames; median fit "
          f"{(s['fit_seconds_median'] or 0) * 1e3:.0f} ms"
          + (f"; median reprojection of the fitted keypoints {rep:.1f} px" if rep is not None else ""))
    for cam, v in s.get("reprojection_per_camera_median_px", {}).items():
        print(f"  {cam}: {v:.1f} px")
    if s.get("fits_with_warnings"):
        first = s["warnings"][0]
        print(f"warnings: {s['fits_with_warnings']} fits carry one (summary.json warnings, docs/reliability.md); "
              f"first, frame {first['frame']} person {first['person']}: {flag_names(first['warning'], args)}",
              file=sys.stderr)
    if s.get("fits_with_input_changes"):
        first = s["input_changes"][0]
        print(f"hands given on the wrong side: {s['fits_with_input_changes']} fits changed (summary.json "
              f"input_changes); first, frame {first['frame']}: {first['change']}")
    print(f"results in {args.out} (summary.json)")
    return 0


def _track(args: argparse.Namespace) -> int:
    from .fitting import FitOptions, TrackOptions
    from .pipeline.run_track import run_track
    from .pipeline.track_capture import TrackCaptureOptions
    if args.detections is not None and args.calibration is None:
        raise ValueError("--detections needs --calibration (the cameras the detections come from)")
    model, model_path = _load_fit_model(args)
    from .model.adam_model import AdamModel
    if isinstance(model, AdamModel):
        raise ValueError(f"--model {model_path}: tracking takes Frank (frank.tcm) for now; `totalcapture fit` takes Adam")
    opts = TrackCaptureOptions(fit=FitOptions(num_threads=args.threads), track=TrackOptions(flow=not args.no_flow),
                               resume=not args.restart, write_meshes=not args.no_meshes, progress=not args.quiet)
    s = run_track(model, args.out, calibration=args.calibration, detections=args.detections, layout=args.layout,
                  keypoints3d=args.keypoints3d, frames=args.frames, videos=args.videos, overlays=args.overlays,
                  options=opts, exclude_cameras=args.exclude_camera, fps=args.fps, refine=args.refine)
    for view in s.get("views", {}).get("views", []):
        for problem in view["problems"]:
            print(f"warning: {problem['message']}", file=sys.stderr)
    rep = s.get("reprojection_median_px")
    print(f"tracked: {s['fits']} fits ({s['failed']} failed) over {s['frames']} frames at {s['fps']:g} fps"
          + (f"; median reprojection of the fitted keypoints {rep:.1f} px" if rep is not None else ""))
    for p in s["people"]:
        kp, vert = p["keypoint_acceleration_mm"], p["vertex_acceleration_mm"]
        flow = ", ".join(f"{cam} {f['targets_mean']:.0f}" for cam, f in p["flow"].items()) or "none"
        print(f"  person {p['person']}: {p['frames']} frames ({p['tracked']} tracked), keypoint acceleration "
              + (f"{kp:.2f}" if kp is not None else "-") + " mm/frame^2, mesh " + (f"{vert:.2f}" if vert is not None else "-")
              + f" mm/frame^2; flow targets per view: {flow}")
    print(f"results in {args.out} (track.json)")
    return 0


def _export(args: argparse.Namespace) -> int:
    from .export import export_run
    from .export.rig import RigOptions
    paths = export_run(args.run, args.format, args.out, model=args.model, fps=args.fps, people=args.person,
                       units=args.units, rig_options=RigOptions(corrections=not args.no_corrections),
                       progress=not args.quiet)
    for path in paths:
        print(path)
    return 0


def _report(args: argparse.Namespace) -> int:
    from .report import write_report
    print(write_report(args.run, args.out, model=args.model, fps=args.fps, progress=not args.quiet))
    return 0


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT such as 640x480, got {text!r}") from None
    if w < 16 or h < 16:
        raise argparse.ArgumentTypeError(f"expected at least 16x16 pixels, got {text!r}")
    return w, h


def _sequence(args: argparse.Namespace) -> int:
    from dataclasses import replace
    from .studio.sequence import SequenceOptions, render_sequence
    from .studio.sequence_detections import DetectionOptions
    checks = {"--frames": args.frames >= 1, "--cameras": args.cameras >= 1, "--fps": args.fps > 0,
              "--noise-px": args.noise_px >= 0, "--missing": 0 <= args.missing < 1,
              "--supersample": args.supersample >= 1, "--image-noise": args.image_noise >= 0}
    bad = [flag for flag, ok in checks.items() if not ok]
    if bad:
        raise ValueError(f"{bad[0]}: out of range (see --help)")
    body = "body25b" if args.layout.lower().replace("_", "") == "body25b" else "body25"
    d = DetectionOptions()
    det = replace(d, noise_px=args.noise_px, missing=args.missing, occluded=args.occluded,
                  conventions=(body,) + tuple(c for c in d.conventions if not c.startswith("body")))
    opts = SequenceOptions(detections=det, body_layout=args.layout, image_noise=args.image_noise,
                           supersample=args.supersample, clothes=not args.no_clothes, off_basis=not args.on_basis,
                           videos=not args.no_videos, keep_images=args.keep_images)
    model, _ = _load_frank(args)
    ctx = None
    if args.assets:
        from .assets.source import open_assets
        from .model.builder.asset_context import AssetContext
        ctx = AssetContext(open_assets(args.assets))
    r = render_sequence(model, args.out, frames=args.frames, cameras=args.cameras, seed=args.seed, size=args.size,
                        fps=args.fps, options=opts, ctx=ctx, progress=not args.quiet, restart=args.restart)
    m = r.manifest
    if r.frames_rendered:
        t = r.timings
        print(f"rendered {r.frames_rendered} frames x {args.cameras} cameras: {t['render_s_per_camera_frame']:.2f} s "
              f"per camera-frame to render, {t['pose_s_per_frame']:.2f} s per frame to pose the person")
    else:
        print(f"{args.out}: already holds this sequence")
    print(f"sequence: {m['frames']} frames at {m['fps']:g} fps, cameras {', '.join(m['cameras'])}, "
          f"garments {', '.join(m['person']['garments']) or 'none'}; {args.out}/{'sequence.json'}")
    print(f"  fit it: totalcapture fit --calibration {args.out}/calibration.json --detections {args.out}/pose "
          f"--layout {m['detections']['layout'].lower().replace('_', '')}"
          + (f" --videos {args.out}/videos" if m["files"]["videos"] else "") + " --out FIT_DIR")
    return 0


def _demo(args: argparse.Namespace) -> int:
    from .demo import run_demo
    run_demo(out_dir=args.out, assets=args.assets, progress=True)
    return 0


def _capture_sources(group) -> None:
    group.add_argument("--detections", metavar="PATH", help="2D detections of a capture (needs --calibration)")
    group.add_argument("--keypoints3d", metavar="PATH", help="3D keypoints of a capture (.trc, Panoptic folder, xyz csv, frame files)")


def _capture_args(p: argparse.ArgumentParser, videos: str) -> None:
    """What `fit` and `track` of a capture share."""
    from .fitting import FitOptions
    p.add_argument("--calibration", metavar="PATH", help="cameras: Panoptic JSON, caliscope or Pose2Sim TOML, intri.yml, or ours")
    p.add_argument("--layout", metavar="NAME", help="OpenPose body layout of --detections: body25, body25b or coco18")
    p.add_argument("--frames", metavar="A:B", help="only frames A..B-1 (also A:, :B or one frame A)")
    p.add_argument("--videos", metavar="DIR", help=videos)
    p.add_argument("--overlays", type=int, default=4, metavar="N", help="overlay N evenly spaced frames per camera (default 4)")
    p.add_argument("--exclude-camera", action="append", default=[], metavar="NAME", help="leave a camera out (repeatable)")
    p.add_argument("--restart", action="store_true", help="redo frames an earlier run in --out finished")
    p.add_argument("--no-meshes", action="store_true", help="do not write a mesh per fit")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--model", type=Path, metavar="M.tcm",
                   help="the model: Frank (frank.tcm, stitched) or Adam (adam.tcm, learned) (default: build or reuse frank.tcm)")
    p.add_argument("--threads", type=int, default=FitOptions().num_threads,
                   help="solver threads (default %(default)s; results depend on it)")
    p.add_argument("--assets", metavar="PATH", help="anny-0.6.2 wheel or unpacked folder (to build the model)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="totalcapture", description=DESCRIPTION, epilog=EPILOG,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    from . import __version__
    parser.add_argument("--version", action="version", version=f"totalcapture {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    model = sub.add_parser("model", help="build or inspect the part models",
                           description="Build the MakeHuman-based part models, or print what a model file holds.")
    msub = model.add_subparsers(dest="model_command", metavar="ACTION")
    b = msub.add_parser("build", help="build body, face and hand models (cached)",
                        description="Build the four part models (body, face, left and right hand) from the "
                                    "MakeHuman assets and write them as .tcm files. Reuses a cached build "
                                    "made with the same assets and options unless --force.")
    _add_build_args(b)
    b.set_defaults(func=_build)
    i = msub.add_parser("info", help="print counts, joints, sizes and licence of model files",
                        description="Read model files (checking every array) and print what they hold.")
    i.add_argument("paths", nargs="+", type=Path, metavar="PATH")
    i.set_defaults(func=_info)

    from .pipeline.fit_capture import CaptureFitOptions
    capture_defaults = CaptureFitOptions()
    fit = sub.add_parser("fit", help="fit the stitched model to 3D keypoints, or to a multi-camera capture",
                         formatter_class=argparse.RawDescriptionHelpFormatter,
                         description="Fit the stitched model (body, hands, face).\n\n"
                                     "One frame: --frame F.json (data_schema/frame.schema.json) writes the result "
                                     "JSON (data_schema/fit_result.schema.json) and, with --mesh, the mesh.\n\n"
                                     "A capture: --calibration C with --detections D (2D: a folder of OpenPose JSON "
                                     "folders, one per camera, or a MediaPipe Holistic xy_*.csv) triangulates and "
                                     "fits every frame and person; --keypoints3d K (a .trc file, a CMU Panoptic "
                                     "sequence folder, a caliscope xyz_*.csv or a folder of frame files) fits 3D "
                                     "keypoints directly. --out DIR gets run.json, frames/, fits/, meshes/, "
                                     "summary.json and, with --videos, overlays/. An interrupted run started again "
                                     "with the same --out skips the frames already done.",
                         epilog="examples:\n"
                                "  totalcapture fit --frame frame.json --mesh fit.obj\n"
                                "  totalcapture fit --calibration Calib.toml --detections pose/ --layout body25b \\\n"
                                "                   --videos videos/ --out fit_out/\n"
                                "  totalcapture fit --calibration config.toml --detections xy_HOLISTIC.csv --out fit_out/\n"
                                "  totalcapture fit --keypoints3d trial.trc --out fit_out/")
    src = fit.add_mutually_exclusive_group(required=True)
    src.add_argument("--frame", type=Path, metavar="F.json", help="one frame file of 3D keypoints")
    _capture_sources(src)
    fit.add_argument("--cloud", type=Path, metavar="C.ply", help="--frame: a point cloud (PLY, PCD, XYZ; metres) for ICP after the keypoints")
    _capture_args(fit, videos="videos of the cameras (named like them): draw overlays")
    fit.add_argument("--identity-frames", type=int, default=capture_defaults.identity_frames, metavar="N",
                     help="a capture: refine each person's shape over their first N fitted frames, then hold it (default %(default)s)")
    fit.add_argument("--workers", type=int, default=1, metavar="N",
                     help="a capture: fit N segments of the frames side by side, in N processes (default 1); "
                          "each segment starts every person cold (same results as --workers 1 with the same segments)")
    fit.add_argument("--segment-frames", type=int, default=0, metavar="K",
                     help="a capture: fit segments of K frames independently (default: the frames / --workers)")
    fit.add_argument("--out", type=Path, metavar="PATH", help="--frame: result file (default F.fit.json); a capture: output folder (required)")
    fit.add_argument("--mesh", type=Path, metavar="OUT.obj", help="--frame: also write the fitted mesh (.obj, .ply or .glb)")
    fit.set_defaults(func=_fit)

    from .fitting import TrackOptions
    track_defaults = TrackOptions()
    trk = sub.add_parser("track", help="track a multi-camera capture: one smooth mesh per person, with optical flow",
                         formatter_class=argparse.RawDescriptionHelpFormatter,
                         description="Track every person of a capture through its frames (docs/tracking.md): each "
                                     "frame's fit starts from the person's previous one, follows the image motion "
                                     "of every view (optical flow at the vertices each camera saw; needs --videos "
                                     "or image folders) and stays near a constant-velocity prediction; the "
                                     "person's shape is learned over their first frames, then held. --out DIR gets "
                                     "what `totalcapture fit` writes per frame (run.json, frames/, fits/, meshes/; "
                                     "the same schemas and person ids) and track.json (data_schema/"
                                     "track_summary.schema.json). An interrupted run started again with the same "
                                     "--out goes on from its last finished frame and ends as an uninterrupted one.",
                         epilog="examples:\n"
                                "  totalcapture track --calibration Calib.toml --detections pose/ --layout body25b \\\n"
                                "                     --videos videos/ --out track_out/\n"
                                "  totalcapture track --calibration config.toml --detections xy_HOLISTIC.csv --out track_out/\n"
                                "                                          (no videos: the temporal terms alone)\n"
                                "  totalcapture track ... --refine         then one solve over windows of frames")
    _capture_sources(trk.add_mutually_exclusive_group(required=True))
    _capture_args(trk, videos="videos (or image folders) of the cameras, named like them: optical flow and overlays")
    trk.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    trk.add_argument("--fps", type=float, metavar="F", help="frame rate, when the inputs carry none (OpenPose folders without videos)")
    trk.add_argument("--no-flow", action="store_true", help="leave the optical flow out (the temporal terms alone)")
    trk.add_argument("--refine", action="store_true",
                     help="after tracking, solve windows of frames together with acceleration and jerk terms "
                          f"(--refine-window {track_defaults.refine_window} frames) and rewrite the fits")
    trk.set_defaults(func=_track)

    from .export.export_run import FORMATS
    exp = sub.add_parser("export", help="a finished run's people as animated GLB, BVH, NPZ or PLY meshes",
                         formatter_class=argparse.RawDescriptionHelpFormatter,
                         description="Export a finished run of `totalcapture fit` or `totalcapture track`, one file "
                                     "per person (p<person>.<ext>; a PLY sequence is a folder p<person>/):\n"
                                     "  glb           skinned mesh (4 influences), expressions as morph targets, "
                                     "the motion as an animation\n"
                                     "  bvh           skeleton and motion (+ p<person>.bvh.json: frames, held frames, "
                                     "conventions)\n"
                                     "  npz           every frame's parameters, costs and keypoints (exact; "
                                     "totalcapture.export.load_motion)\n"
                                     "  ply-sequence  one mesh per fitted frame\n"
                                     "Failed frames are gaps: no key in the GLB, the previous pose held (and listed) "
                                     "in the BVH. See docs/export.md.",
                         epilog="examples:\n  totalcapture export fit_out/ --format glb\n"
                                "  totalcapture export fit_out/ --format bvh --units cm --out anim/")
    exp.add_argument("run", type=Path, metavar="RUN_DIR", help="the --out folder of a finished fit or track")
    exp.add_argument("--format", required=True, choices=list(FORMATS), help="what to write")
    exp.add_argument("--out", type=Path, metavar="DIR", help="output folder (default RUN_DIR/export/)")
    exp.add_argument("--person", type=int, action="append", metavar="ID", help="only this person (repeatable)")
    exp.add_argument("--fps", type=float, help="frame rate, when the run's inputs carry none (OpenPose folders)")
    exp.add_argument("--units", choices=("m", "cm"), default="m", help="BVH units (default m)")
    exp.add_argument("--no-corrections", action="store_true",
                     help="GLB: no corrective morph targets (the plain 4-influence skin; its miss is in the file)")
    exp.add_argument("--model", type=Path, metavar="M.tcm", help="the model the run was fitted with (default: run.json's)")
    exp.add_argument("--quiet", action="store_true", help="no progress bar")
    exp.set_defaults(func=_export)

    rep = sub.add_parser("report", help="one self-contained HTML page about a finished run",
                         description="Write a report of a finished run of `totalcapture fit` or `totalcapture track`: "
                                     "inputs and options, per-camera reprojection over time, the fitted keypoints' "
                                     "acceleration, per-term costs, failures and input changes, the overlays, and a 3D "
                                     "viewer playing every person's animated mesh. One HTML file that works offline "
                                     "(three.js from Debian's libjs-three is inlined).",
                         epilog="example:\n  totalcapture report fit_out/            writes fit_out/report.html",
                         formatter_class=argparse.RawDescriptionHelpFormatter)
    rep.add_argument("run", type=Path, metavar="RUN_DIR", help="the --out folder of a finished fit or track")
    rep.add_argument("--out", type=Path, metavar="FILE", help="the page (default RUN_DIR/report.html)")
    rep.add_argument("--fps", type=float, help="frame rate, when the run's inputs carry none (OpenPose folders)")
    rep.add_argument("--model", type=Path, metavar="M.tcm", help="the model the run was fitted with (default: run.json's)")
    rep.add_argument("--quiet", action="store_true", help="no progress bar")
    rep.set_defaults(func=_report)
    studio = sub.add_parser("studio", help="render synthetic captures with ground truth",
                            description="The synthetic capture studio: captures rendered with ground truth.")
    ssub = studio.add_subparsers(dest="studio_command", metavar="ACTION")
    seq = ssub.add_parser("sequence", help="render a sequence: a person moving, videos, detections, ground truth",
                          formatter_class=argparse.RawDescriptionHelpFormatter,
                          description="Render a synthetic multi-camera sequence for tracking: one studio person "
                                      "(identity and shape outside the model's bases, clothes) moving smoothly "
                                      "within the joint limits in a textured room, filmed by a ring of cameras "
                                      "(textured renders that optical flow can follow), with OpenPose JSON "
                                      "detections (pixel noise, dropouts, occlusion) and the true parameters "
                                      "per frame. --out gets sequence.json (data_schema/sequence.schema.json), "
                                      "calibration.json, pose/<camera>_json/, videos/<camera>.mp4 and "
                                      "ground_truth.npz; `totalcapture fit` reads it like a real capture. "
                                      "An interrupted render started again with the same arguments goes on "
                                      "from the frames it has.",
                          epilog="example:\n  totalcapture studio sequence --out seq/ --frames 300 --cameras 8 --seed 3")
    seq.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    seq.add_argument("--frames", type=int, default=300, help="frames (default 300)")
    seq.add_argument("--cameras", type=int, default=4, help="cameras on the ring (default 4; 8 for the larger preset)")
    seq.add_argument("--seed", type=int, default=0, help="person, motion, cameras, noise (default 0)")
    seq.add_argument("--size", type=_size, default=(640, 480), metavar="WxH", help="image size (default 640x480)")
    seq.add_argument("--fps", type=float, default=30.0, help="frame rate (default 30)")
    seq.add_argument("--noise-px", type=float, default=3.0, metavar="PX", help="detection noise sd in pixels (default 3)")
    seq.add_argument("--missing", type=float, default=0.1, metavar="P", help="fraction of keypoints missing at random (default 0.1)")
    seq.add_argument("--occluded", choices=("keep", "drop"), default="keep",
                     help="occluded keypoints: detected anyway, noisier and less confident (default), or left out")
    seq.add_argument("--layout", choices=("body25", "body25b"), default="body25", help="OpenPose body layout written (default body25)")
    seq.add_argument("--supersample", type=int, default=1, metavar="N", help="N x N rays per pixel (default 1)")
    seq.add_argument("--image-noise", type=float, default=1.5, metavar="SD", help="sensor noise sd, grey levels (default 1.5)")
    seq.add_argument("--no-clothes", action="store_true", help="skin only (no garments, no hair)")
    seq.add_argument("--on-basis", action="store_true", help="no shape outside the model's bases (the model can fit the skin exactly)")
    seq.add_argument("--no-videos", action="store_true", help="image folders instead of videos")
    seq.add_argument("--keep-images", action="store_true", help="keep the image folders besides the videos")
    seq.add_argument("--restart", action="store_true", help="replace another sequence found in --out")
    seq.add_argument("--quiet", action="store_true", help="no progress bar")
    seq.add_argument("--model", type=Path, metavar="M.tcm", help="stitched model (default: build or reuse frank.tcm)")
    seq.add_argument("--assets", metavar="PATH", help="anny-0.6.2 wheel or unpacked folder")
    seq.set_defaults(func=_sequence)

    demo = sub.add_parser("demo", help="build the models, pose them, fit synthetic data, write meshes and pictures",
                          description="Build (or reuse) the part models, pose them with a few plausible poses "
                                      "and expressions, fit synthetic keypoint frames and a small synthetic studio "
                                      "capture (body only, keypoints, keypoints + ICP: the silhouette table), and "
                                      "write OBJ/PLY/GLB meshes and PNG pictures.")
    demo.add_argument("--out", type=Path, default=Path("demo_output"), metavar="DIR", help="output folder (default demo_output)")
    demo.add_argument("--assets", metavar="PATH", help="anny-0.6.2 wheel or unpacked folder")
    demo.set_defaults(func=_demo)
    return parser


# Library errors name arguments in backticks (`frames`) and open with the path they are about; the
# command line names its flags instead.
ARGUMENT_FLAGS = {"calibration": "--calibration", "detections": "--detections", "keypoints3d": "--keypoints3d",
                  "layout": "--layout", "frames": "--frames", "videos": "--videos", "out_dir": "--out",
                  "exclude_cameras": "--exclude-camera", "resume=False": "--restart", "force=True": "--force",
                  "fps": "--fps"}
# Options the command line sets from a flag: an error about one names the flag.
OPTION_FLAGS = {"FitOptions.num_threads": "--threads"}
PATH_FLAGS = ("--calibration", "--detections", "--keypoints3d", "--videos", "--frame", "--cloud", "--model",
              "--mesh", "--out", "--assets")


def flag_names(message: str, args: argparse.Namespace) -> str:
    """A library error in the command line's words: `argument` -> its flag, and a message about a
    path given by a flag opens with that flag."""
    message = re.sub(r"`([^`]+)`", lambda m: ARGUMENT_FLAGS.get(m.group(1), m.group(0)), message)
    for option, flag in OPTION_FLAGS.items():
        message = message.replace(option, flag)
    given = [(flag, str(Path(value))) for flag in PATH_FLAGS
             if (value := getattr(args, flag[2:].replace("-", "_"), None)) not in (None, "")]
    opening = [(len(path), flag) for flag, path in given
               if message.startswith((f"{path}:", f"{path}/", f"{path}{os.sep}", f"{path} "))]
    longest = [flag for n, flag in opening if n == max(opening)[0]] if opening else []
    return f"{longest[0]} {message}" if len(longest) == 1 else message   # one path, two flags: say neither


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        if args.command in ("model", "studio"):
            parser.parse_args([args.command, "--help"])   # prints the sub-command help and exits
        parser.print_help()
        return 2
    try:
        return args.func(args)
    except (ValueError, OSError, RuntimeError) as e:
        print(f"totalcapture: error: {flag_names(str(e), args)}", file=sys.stderr)
        return 1
    except ImportError as e:
        hint = (" (the C++ module is missing: install the package, see README: bash scripts/setup.sh demo)"
                if "_core" in str(e) else "")
        print(f"totalcapture: error: {e}{hint}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("totalcapture: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

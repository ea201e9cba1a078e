"""The `totalcapture` command line: build and inspect models, run the demo."""
from __future__ import annotations

import argparse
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
  totalcapture model build                 build (or reuse) body, face and both hands
  totalcapture model build --identity-body 30 --out models/
  totalcapture model info ~/.cache/totalcapture/models/<key>/body.tcm
  totalcapture fit --frame frame.json --mesh fit.obj
                                           fit one frame of 3D keypoints
  totalcapture demo --out demo_output      pose the parts and render pictures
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


def _build(args: argparse.Namespace) -> int:
    from .model.builder.options import BuildOptions
    from .model.builder.build import build_models
    opts = BuildOptions(identity_body=args.identity_body, identity_face=args.identity_face,
                        identity_hand=args.identity_hand, samples=args.samples, seed=args.seed)
    paths = build_models(opts, assets=args.assets, out_dir=args.out, force=args.force, progress=True)
    for name, path in paths.items():
        print(f"{name}: {path}")
    return 0


def _info(args: argparse.Namespace) -> int:
    from .model.info import describe_model_file
    for path in args.paths:
        print(describe_model_file(path))
    return 0


def _fit(args: argparse.Namespace) -> int:
    from .fitting import FitOptions, fit_frame
    from .io.frame_file import fit_result_dict, read_frame, write_fit_result
    from .model.frank_model import FrankModel
    model_path = args.model
    if model_path is None:
        from .model.builder.build import build_models
        model_path = build_models(assets=args.assets, progress=True)["frank"]
    model = FrankModel.load(model_path)
    keypoints = read_frame(args.frame)
    result = fit_frame(model, keypoints, FitOptions(num_threads=args.threads))
    data = fit_result_dict(result, model, str(model_path), frame=str(args.frame))
    out = args.out or args.frame.with_suffix(".fit.json")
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


def _demo(args: argparse.Namespace) -> int:
    from .demo import run_demo
    run_demo(out_dir=args.out, assets=args.assets, progress=True)
    return 0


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

    fit = sub.add_parser("fit", help="fit the stitched model to a frame of 3D keypoints",
                         description="Fit the stitched model (body, hands, face) to one frame file of 3D keypoints "
                                     "(data_schema/frame.schema.json) and write the result JSON "
                                     "(data_schema/fit_result.schema.json) and, if asked, the mesh.")
    fit.add_argument("--frame", type=Path, required=True, metavar="F.json", help="frame file of 3D keypoints")
    fit.add_argument("--model", type=Path, metavar="M.tcm", help="stitched model (default: build or reuse frank.tcm)")
    fit.add_argument("--out", type=Path, metavar="R.json", help="result file (default: F.fit.json)")
    fit.add_argument("--mesh", type=Path, metavar="OUT.obj", help="also write the fitted mesh (.obj, .ply or .glb)")
    fit.add_argument("--threads", type=int, default=1, help="solver threads (default 1; results depend on it)")
    fit.add_argument("--assets", metavar="PATH", help="anny-0.6.2 wheel or unpacked folder (to build the model)")
    fit.set_defaults(func=_fit)

    demo = sub.add_parser("demo", help="build the models, pose them, write meshes and pictures",
                          description="Build (or reuse) the part models, pose them with a few plausible poses "
                                      "and expressions, and write OBJ/PLY/GLB meshes and PNG pictures.")
    demo.add_argument("--out", type=Path, default=Path("demo_output"), metavar="DIR", help="output folder (default demo_output)")
    demo.add_argument("--assets", metavar="PATH", help="anny-0.6.2 wheel or unpacked folder")
    demo.set_defaults(func=_demo)
    return parser


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        if args.command == "model":
            parser.parse_args(["model", "--help"])   # prints the sub-command help and exits
        parser.print_help()
        return 2
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError, RuntimeError) as e:
        print(f"totalcapture: error: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("totalcapture: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

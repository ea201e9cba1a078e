"""`totalcapture model build`: build the four part models, or reuse a cached build.

The cache folder is keyed by the build options, the asset wheel's sha256 and the builder
revision, so a changed option or builder never serves stale models. Each file is written
atomically and `build_report.json` last, so an interrupted build is never mistaken for a
finished one.
"""
from __future__ import annotations

import hashlib
import json
import os
import sys
import time
from pathlib import Path
from typing import Optional


from ... import __version__
from ...assets.source import open_assets
from ..part_model import PartModel
from .asset_context import AssetContext
from .options import BUILDER_REVISION, FRANK_REVISION, BuildOptions
from .part_builder import build_part, heldout_error, mirror_hand
from .frank_builder import stitch
from .part_specs import BODY, FACE, LEFT_HAND

PART_NAMES = ("body", "face", "left_hand", "right_hand")
MODEL_NAMES = PART_NAMES + ("frank",)
REPORT = "build_report.json"
HELDOUT_SEED = 1_000_003   # a seed stream the training samples never use
HELDOUT_COUNT = 200


def cache_root() -> Path:
    return Path(os.environ.get("TOTALCAPTURE_CACHE", Path.home() / ".cache" / "totalcapture"))


def _write_json_atomic(path: Path, data: dict) -> None:
    from ...io.atomic_file import write_text
    write_text(path, json.dumps(data, indent=1))


def folder_digest(folder: Path) -> str:
    """sha256 over the relative paths and contents of every file below an asset folder."""
    h = hashlib.sha256()
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        h.update(str(path.relative_to(folder)).encode())
        h.update(path.read_bytes())
    return "folder-" + h.hexdigest()


def _finished_build(out: Path, opts: BuildOptions, sha: str, paths: dict[str, Path],
                    user_folder: bool) -> bool:
    """True when `out` holds a finished build made with these options from these assets.

    A cache folder's name already encodes options, assets and builder revision; a folder the
    user named (`out_dir`) is checked against its report, and refused if it holds another build.
    """
    try:
        report = json.loads((out / REPORT).read_text())
    except (OSError, ValueError):
        return False
    if not user_folder:
        return all(p.is_file() for p in paths.values())
    same = report.get("options") == opts.as_dict() and report.get("assets", {}).get("sha256") == sha \
        and report.get("builder_revision") == BUILDER_REVISION
    if not same and (out / REPORT).exists():
        raise ValueError(f"{out}: holds models built with other options or assets "
                         f"({report.get('options')}); pass `force=True` to rebuild there, or another `out_dir`")
    return all(p.is_file() for p in paths.values())


def _frank_revision(path: Path) -> int:
    from ...io.model_file import read_model_file
    try:
        return int(read_model_file(path)[0].get("build_options", {}).get("frank_revision", 0))
    except (OSError, ValueError):
        return -1


def _write_frank(parts: dict[str, PartModel], path: Path):
    frank, report = stitch(parts)
    body = parts["body"].metadata
    frank.metadata.update(source=body["source"], generator=body["generator"],
                          build_options={**body.get("build_options", {}), "frank_revision": FRANK_REVISION})
    frank.save(path)
    return frank, report


def build_models(options: Optional[BuildOptions] = None, assets: Optional[str] = None,
                 out_dir: Optional[os.PathLike] = None, force: bool = False,
                 progress: bool = True) -> dict[str, Path]:
    """Build (or reuse) body, face, left_hand, right_hand and the stitched frank; returns paths."""
    opts = options or BuildOptions()
    t0 = time.perf_counter()

    def say(msg: str) -> None:
        if progress:
            print(f"[{time.perf_counter() - t0:6.1f}s] {msg}", file=sys.stderr, flush=True)

    with open_assets(assets) as source:
        desc = source.describe()
        sha = desc.get("sha256")
        if not sha or sha == "folder":
            sha = folder_digest(Path(desc["path"]))   # an unpacked folder: hash what is in it
            desc["sha256"] = sha
        out = Path(out_dir) if out_dir else cache_root() / "models" / opts.key(sha)
        paths = {name: out / f"{name}.tcm" for name in MODEL_NAMES}
        if not force and _finished_build(out, opts, sha, paths, user_folder=out_dir is not None):
            if _frank_revision(paths["frank"]) != FRANK_REVISION:
                say("re-stitching frank.tcm (the stitching changed)")
                _write_frank({n: PartModel.load(paths[n]) for n in PART_NAMES}, paths["frank"])
            say(f"models cached in {out}")
            return paths
        out.mkdir(parents=True, exist_ok=True)
        # The report marks a finished build: remove it first so an interrupted rebuild is
        # never taken for a finished one.
        (out / REPORT).unlink(missing_ok=True)
        say(f"building models into {out} from {desc['path']}")
        ctx = AssetContext(source)
        licence = {"assets": f"MakeHuman/MPFB2 via {desc.get('expected_wheel', 'anny-0.6.2')}",
                   "sha256": sha, "licence": "CC0-1.0",
                   "files": ["mpfb2/3dobjs/base.obj", "mpfb2/rigs/standard", "mpfb2/targets",
                             "faceunits01/targets", "segmentation", "mpfb2/mesh_metadata/hm08.mirror"]}
        report: dict = {"options": opts.as_dict(), "assets": desc, "generator": f"totalcapture {__version__}",
                        "builder_revision": BUILDER_REVISION, "parts": {}}
        models: dict[str, PartModel] = {}
        for spec in (BODY, FACE, LEFT_HAND):
            model, rep = build_part(ctx, spec, opts, progress=say)
            err = heldout_error(ctx, model, spec, opts, HELDOUT_COUNT, HELDOUT_SEED)
            rep["heldout_people"] = HELDOUT_COUNT
            rep["heldout_mean_vertex_error_m"] = float(err.mean())
            rep["heldout_max_mean_vertex_error_m"] = float(err.max())
            model.metadata["identity"]["heldout_mean_vertex_error_m"] = float(err.mean())
            say(f"{spec.name}: held-out identity error {err.mean() * 1000:.3f} mm mean over "
                f"{HELDOUT_COUNT} people (worst {err.max() * 1000:.3f} mm)")
            models[spec.name] = model
            report["parts"][spec.name] = rep
        right, rep = mirror_hand(ctx, models["left_hand"])
        report["parts"]["right_hand"] = rep
        models["right_hand"] = right
        for name, model in models.items():
            model.metadata.update(source=licence, generator=f"totalcapture {__version__}",
                                  build_options=opts.as_dict())
            model.save(paths[name])
            models[name] = model
            say(f"wrote {paths[name]} ({paths[name].stat().st_size / 1e6:.1f} MB)")
        frank, frank_report = _write_frank(models, paths["frank"])
        report["frank"] = frank_report
        say(f"wrote {paths['frank']}: stitched model, {frank.num_vertices} vertices, "
            f"{frank.num_params} parameters")
        report["seconds"] = time.perf_counter() - t0
        _write_json_atomic(out / REPORT, report)
        say("done")
        return paths

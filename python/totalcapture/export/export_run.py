"""`totalcapture export`: a finished run's people as GLB, BVH, NPZ or a PLY sequence.

    paths = export_run("fit_out/", "glb")               # fit_out/export/p0.glb, p1.glb, ...

One file per person (`p<person>.<ext>`; a PLY sequence is a folder `p<person>/`), named after
the run's person ids. Everything is read and checked before anything is written; files are
staged in a temporary folder beside the output and moved into place only when all are whole.
"""
from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Callable, Optional, Sequence

import numpy as np

from ..io.atomic_file import write_text
from ..model.frank_model import FrankModel
from ..model.model_key import model_key
from ..progress import ProgressBar
from ..schemas import validate_written
from .bvh import held_rows, sidecar, write_bvh
from .frank_forward import core_model
from .glb import write_glb
from .motion import PersonMotion, frame_rate_of, identity_deviation_m, read_motion
from .npz import write_npz
from .ply_sequence import write_mesh_ply
from .rig import RigOptions, build_rig
from .run_reader import RunError, RunFolder, load_run_model, open_run
from .skeleton import build_skeleton, local_rotations, root_position


class _Job:
    """What every writer gets: the run, the model, the options and the progress bar."""

    def __init__(self, run: RunFolder, model: FrankModel, rig_options: RigOptions, units: str, bar: ProgressBar):
        self.run, self.model, self.rig_options, self.units, self.bar = run, model, rig_options, units, bar

    def info(self, motion: PersonMotion) -> dict:
        return {"run": str(self.run.path.resolve()), "run_format": self.run.run["format"],
                "model": str(self.model.metadata.get("path", "")), "person": motion.person}


def _write_glb(job: _Job, motion: PersonMotion, stage: Path) -> list[Path]:
    rig = build_rig(job.model, motion, job.rig_options)
    job.bar.advance(WRITE_COST["glb"] * motion.num_frames)
    dev = identity_deviation_m(job.model, motion)
    extras = {**job.info(motion), "model_key": model_key(job.model), "frame_rate": motion.frame_rate,
              "frame_rate_source": motion.frame_rate_source, "units": "metre", "axes": "+Y up, facing +Z",
              "keyed_frames": [int(f) for f in motion.frames[rig.keyed]],
              "gaps": [int(f) for f, ok in zip(motion.frames, motion.fitted) if not ok],
              "skinning": {**rig.errors, "corrective_targets": rig.corrections.count},
              "identity": {"frames_with_another_identity": int(np.sum(dev > 0)),
                           "largest_vertex_shift_mm": float(np.nanmax(dev) * 1e3) if np.isfinite(dev).any() else 0.0}}
    return [write_glb(stage / f"p{motion.person}.glb", rig, f"p{motion.person}", extras)]


def _write_bvh(job: _Job, motion: PersonMotion, stage: Path) -> list[Path]:
    model = job.model
    skeleton = build_skeleton(model, motion.identity_params)
    baked = motion.baked(model)[held_rows(motion.fitted)]
    rotations = local_rotations(model, skeleton, baked)
    root = root_position(skeleton, baked[:, model.block("translation")])
    job.bar.advance(motion.num_frames)
    path = write_bvh(stage / f"p{motion.person}.bvh", skeleton, rotations, root, 1.0 / motion.frame_rate, job.units)
    side = stage / f"p{motion.person}.bvh.json"
    data = sidecar(motion.frames, motion.fitted, motion.frame_rate, job.units,
                   {**job.info(motion), "joints": skeleton.names, "frame_rate_source": motion.frame_rate_source})
    validate_written(data, "export_bvh_sidecar", f"{side} (being written)")
    write_text(side, json.dumps(data, indent=1))
    return [path, side]


def _write_npz(job: _Job, motion: PersonMotion, stage: Path) -> list[Path]:
    job.bar.advance(motion.num_frames)
    return [write_npz(stage / f"p{motion.person}.npz", job.model, motion, job.info(motion))]


def _write_ply_sequence(job: _Job, motion: PersonMotion, stage: Path) -> list[Path]:
    folder = stage / f"p{motion.person}"
    folder.mkdir()
    core = core_model(job.model)
    for frame, ok, x in zip(motion.frames, motion.fitted, motion.params):
        if ok:
            write_mesh_ply(folder / f"{int(frame):06d}.ply", np.asarray(core.forward(x)), job.model.faces)
        job.bar.advance(1)
    return [folder]


# Writing one frame costs about this many times reading it (for the progress bar's ETA).
WRITE_COST = {"glb": 6, "bvh": 1, "npz": 1, "ply-sequence": 1}

# format -> (writer, file suffix in the output, needs the frame rate)
FORMATS: dict[str, tuple[Callable, str, bool]] = {
    "glb": (_write_glb, ".glb", True),
    "bvh": (_write_bvh, ".bvh", True),
    "npz": (_write_npz, ".npz", True),
    "ply-sequence": (_write_ply_sequence, "", False),
}


def export_run(run_dir: str | os.PathLike, format: str, out_dir: Optional[str | os.PathLike] = None, *,
               model: Optional[FrankModel | str | os.PathLike] = None, fps: Optional[float] = None,
               people: Optional[Sequence[int]] = None, units: str = "m",
               rig_options: RigOptions = RigOptions(), progress: bool = False) -> list[Path]:
    """Write one file per person of the run; returns the paths written (in out_dir)."""
    if format not in FORMATS:
        raise ValueError(f"format: {format!r} is not one of {', '.join(FORMATS)}")
    if units not in ("m", "cm"):
        raise ValueError(f"units: expected m or cm, got {units!r}")
    writer, _, needs_rate = FORMATS[format]
    run = open_run(run_dir)
    model = load_run_model(run, model)
    rate = _rate(run, fps, needs_rate)
    chosen = _people(run, people)
    out = Path(out_dir) if out_dir is not None else run.path / "export"
    if out.exists() and not out.is_dir():
        raise ValueError(f"{out}: exists and is not a folder")
    bar = ProgressBar((1 + WRITE_COST[format]) * len(chosen) * len(run.frame_ids), f"export {format}",
                      enabled=progress)
    motions = []
    for person in chosen:
        motions.append(read_motion(run, model, person, frame_rate=rate))
        bar.advance(len(run.frame_ids))
    job = _Job(run, model, rig_options, units, bar)
    out.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(dir=out, prefix=".export-"))
    try:
        staged = [p for m in motions for p in writer(job, m, stage)]
        return [_move_into(out, p) for p in staged]
    finally:
        shutil.rmtree(stage, ignore_errors=True)
        bar.finish()


def _rate(run: RunFolder, fps: Optional[float], needed: bool) -> tuple[float, str]:
    try:
        return frame_rate_of(run, fps)
    except RunError:
        if needed:
            raise
        return 1.0, "none (a PLY sequence has no times)"


def _people(run: RunFolder, people: Optional[Sequence[int]]) -> list[int]:
    if people is None:
        return run.people
    unknown = sorted(set(people) - set(run.people))
    if unknown:
        raise ValueError(f"people: {unknown} not in the run {run.path} (its people: {run.people})")
    return sorted(set(people))


def _move_into(out: Path, staged: Path) -> Path:
    target = out / staged.name
    if target.is_dir() and staged.is_dir():
        shutil.rmtree(target)
    os.replace(staged, target)
    return target

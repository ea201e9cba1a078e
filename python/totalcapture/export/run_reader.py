"""Read a finished run of `totalcapture fit` (capture) or `totalcapture track` for export.

A run folder holds run.json (inputs, options, the model), fits/<frame>_p<person>.json (one fit
result per frame and person, data_schema/fit_result.schema.json) and, once finished,
summary.json (fit) or track.json (track). frames/<frame>.json (fit runs) say which people failed
in a frame and why; without them a frame with no fit file for a person is a gap.
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from ..io.text_files import read_json
from ..model.frank_model import FrankModel
from ..model.model_key import model_key

RUN_FORMATS = ("totalcapture-capture-run", "totalcapture-track-run")
FINISHED_MARKERS = ("summary.json", "track.json")
FIT_NAME = re.compile(r"^(\d+)_p(\d+)\.json$")


class RunError(ValueError):
    """The run folder cannot be exported (unfinished, empty, another model, a bad file)."""


@dataclass
class RunFolder:
    path: Path
    run: dict                                   # run.json
    finished: dict                              # summary.json or track.json
    finished_file: str                          # which of the two
    frame_ids: list[int]                        # every frame of the run, sorted
    fit_files: dict[int, dict[int, Path]]       # person -> frame -> fit file
    frame_records: dict[int, dict] = field(default_factory=dict)   # frames/<frame>.json (fit runs)

    @property
    def people(self) -> list[int]:
        return sorted(self.fit_files)


def open_run(run_dir: str | os.PathLike) -> RunFolder:
    """The run's files, checked: raises RunError naming the file for an unfinished or empty run."""
    path = Path(run_dir)
    if not path.is_dir():
        raise RunError(f"{path}: not a folder (give the --out folder of totalcapture fit or track)")
    run_file = path / "run.json"
    if not run_file.is_file():
        raise RunError(f"{run_file}: not found: {path} is not the output folder of totalcapture fit or track")
    run = _read(run_file)
    if run.get("format") not in RUN_FORMATS:
        raise RunError(f"{run_file}: format: {run.get('format')!r} is not a run ({' or '.join(RUN_FORMATS)})")
    if not isinstance(run.get("model"), str):
        raise RunError(f"{run_file}: model: missing (the model file the run was fitted with)")
    marker = next((m for m in FINISHED_MARKERS if (path / m).is_file()), None)
    if marker is None:
        raise RunError(f"{path}: unfinished run: neither {' nor '.join(FINISHED_MARKERS)} exists (the run was "
                       f"interrupted or is still going; run the same command again to finish it)")
    finished = _read(path / marker)
    fits = _fit_files(path / "fits")
    records = _frame_records(path / "frames")
    frame_ids = sorted(set(records) | {f for per in fits.values() for f in per})
    if not fits:
        failed = sum(1 for r in records.values() for p in r.get("people", []) if p.get("status") != "fitted")
        raise RunError(f"{path / 'fits'}: empty run: no fit results ({len(frame_ids)} frames, {failed} failed fits)")
    return RunFolder(path=path, run=run, finished=finished, finished_file=marker, frame_ids=frame_ids,
                     fit_files=fits, frame_records=records)


def _read(path: Path) -> dict:
    try:
        data = read_json(path)
    except ValueError as e:
        raise RunError(str(e)) from None
    if not isinstance(data, dict):
        raise RunError(f"{path}: expected a JSON object")
    return data


def _fit_files(folder: Path) -> dict[int, dict[int, Path]]:
    out: dict[int, dict[int, Path]] = {}
    if folder.is_dir():
        for p in folder.iterdir():
            m = FIT_NAME.match(p.name)
            if m:
                out.setdefault(int(m.group(2)), {})[int(m.group(1))] = p
    return out


def _frame_records(folder: Path) -> dict[int, dict]:
    out = {}
    if folder.is_dir():
        for p in sorted(folder.glob("*.json")):
            if p.stem.isdigit():
                rec = _read(p)
                out[int(rec.get("frame", int(p.stem)))] = rec
    return out


def load_run_model(run: RunFolder, model: Optional[FrankModel | str | os.PathLike] = None) -> FrankModel:
    """The model the run was fitted with (run.json's, or the one given), checked against the run."""
    run_file = run.path / "run.json"
    if model is None:
        path = Path(run.run["model"])
        if not path.is_file():
            raise RunError(f"{run_file}: model: {path} does not exist any more; give the model file the run "
                           f"was fitted with")
        model = FrankModel.load(path)
    elif not isinstance(model, FrankModel):
        model = FrankModel.load(model)
    recorded = run.run.get("model_key")
    if recorded is not None and recorded != model_key(model):
        raise RunError(f"{run_file}: model_key: the run was fitted with another model version ({recorded}) than "
                       f"{model.metadata.get('path', 'the model given')} ({model_key(model)})")
    return model


def read_fit(path: Path, model: FrankModel) -> dict:
    """A fit result with its parameter vector under "params"; RunError names the file and field."""
    data = _read(path)
    if data.get("format") != "totalcapture-fit-result":
        raise RunError(f"{path}: format: {data.get('format')!r} is not a fit result")
    pars = data.get("parameters")
    if not isinstance(pars, dict):
        raise RunError(f"{path}: parameters: missing")
    x = model.zero_params()
    for b in model.blocks:
        v = pars.get(b["name"])
        if not isinstance(v, list) or len(v) != b["size"]:
            got = "missing" if v is None else f"{len(v) if isinstance(v, list) else type(v).__name__} values"
            raise RunError(f"{path}: parameters/{b['name']}: {got}, the model has {b['size']}: the run was fitted "
                           f"with another model version")
        x[model.block(b["name"])] = v
    if not np.all(np.isfinite(x)):
        raise RunError(f"{path}: parameters: not finite numbers")
    data["params"] = x
    return data

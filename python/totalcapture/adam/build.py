"""Build Adam (METHOD.md section 4) from a built Frank, or reuse a cached build.

1. register the training people (and a few held-out ones) in the studio: Frank fitted to each
   frame's keypoints and cloud, the normal displacement onto the cloud, un-posed (person.py);
2. the identity PCA of the registered rest meshes and joints, K_A components; the held-out
   people's reconstruction error against K;
3. the keypoint regressors: the studio's detections teach the conventions no real detector teaches,
   from the registered meshes; the real captures teach theirs (real_captures.py), from fits of
   their first 70 % of frames, fitted again with what was learned (`regression_rounds`);
4. adam.tcm and adam_report.json (written last: it marks a finished build).

The cache folder `<Frank's folder>/adam/<key>/` is keyed by frank.tcm's sha256, the options, the
real captures' digest and ADAM_REVISION; registered people are kept in its work/ folder, so an
interrupted build goes on where it stopped. The same inputs give the same file, byte for byte.
"""
from __future__ import annotations

import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from .. import __version__
from ..io.atomic_file import write_text
from ..model.adam_model import AdamModel, check_adam_source, file_sha256
from ..model.builder.adam_assembly import assemble_adam
from ..model.builder.adam_template import AdamTemplate, adam_template
from ..model.builder.identity_pca import IdentityPCA, fit_identity_pca
from ..model.frank_model import FrankModel
from .keypoint_regression import learn_all, skinning_joints
from .options import ADAM_REVISION, AdamOptions
from .person import RegisteredPerson, cached_person, register_person
from .real_captures import (REAL_CAPTURES, fit_people, learnable, read_real_capture, real_data_digest,
                            stacked_targets, training_frames)
from .registration import RegistrationError

ADAM_FILE = "adam.tcm"
REPORT = "adam_report.json"
MAX_FAILED_FRACTION = 0.1      # more registrations than this failing stops the build
HELDOUT_KS = (0, 1, 2, 5, 10, 20, 30, 40)
GROUPS = {"body25": "body", "body25b": "body", "coco19": "body", "mediapipe33": "body",
          "hand21_left": "hands", "hand21_right": "hands", "face70": "face"}


def _say(progress: bool, t0: float) -> Callable[[str], None]:
    def say(msg: str) -> None:
        if progress:
            print(f"[{time.perf_counter() - t0:6.1f}s] adam: {msg}", file=sys.stderr, flush=True)
    return say


# ---- 1. registration, in worker processes ---------------------------------------------------
_WORKER: dict = {}
THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


@contextmanager
def single_threaded_workers():
    """A spawn context whose fresh worker processes run BLAS on one thread: `workers` processes
    share the cores (BLAS threads on top would fight over them), and one thread sums in one order
    every time. The variables are read when a worker imports numpy; restored afterwards."""
    import multiprocessing
    saved = {v: os.environ.get(v) for v in THREAD_VARIABLES}
    os.environ.update({v: "1" for v in THREAD_VARIABLES})
    try:
        yield multiprocessing.get_context("spawn")
    finally:
        for v, value in saved.items():
            if value is None:
                os.environ.pop(v, None)
            else:
                os.environ[v] = value


def _worker_init(frank_path: str, assets: Optional[str], options: AdamOptions) -> None:
    from ..assets.source import open_assets
    from ..model.builder.asset_context import AssetContext
    from .training_set import TrainingStudio
    frank = FrankModel.load(frank_path)
    ctx = AssetContext(open_assets(assets))
    _WORKER.update(frank=frank, tmpl=adam_template(frank), studio=TrainingStudio(frank, ctx, options),
                   options=options)


def _register(job: tuple[int, int, str]) -> tuple[int, Optional[str]]:
    """Register one person into the work folder; (seed, error message or None)."""
    seed, frames, work = job
    w = _WORKER
    try:
        person = register_person(w["frank"], w["tmpl"], w["studio"], seed, frames, w["options"])
    except RegistrationError as e:
        return seed, str(e)
    person.save(Path(work) / f"person_{seed}.npz")
    return seed, None


def register_people(frank_path: Path, assets: Optional[str], options: AdamOptions, seeds: list[int], frames: int,
                    work: Path, say: Callable[[str], None]) -> tuple[dict[int, RegisteredPerson], dict[int, str]]:
    """Every person of `seeds` registered (or read back from `work`); failures by seed."""
    done = {s: p for s in seeds if (p := cached_person(work, s)) is not None}
    todo = [s for s in seeds if s not in done]
    failed: dict[int, str] = {}
    if todo:
        say(f"registering {len(todo)} people x {frames} frames ({len(done)} already in {work})")
        jobs = [(s, frames, str(work)) for s in todo]
        workers = max(1, min(options.workers, len(jobs)))
        with single_threaded_workers() as context, \
                ProcessPoolExecutor(workers, mp_context=context, initializer=_worker_init,
                                    initargs=(str(frank_path), assets, options)) as pool:
            for n, (seed, error) in enumerate(pool.map(_register, jobs), 1):
                if error:
                    failed[seed] = error
                    say(f"  {error} (left out)")
                else:
                    done[seed] = RegisteredPerson.load(work / f"person_{seed}.npz")
                if n % max(1, len(jobs) // 10) == 0 or n == len(jobs):
                    say(f"  registered {n}/{len(jobs)}")
    return done, failed


def training_people(frank_path: Path, assets: Optional[str], options: AdamOptions, work: Path,
                    say: Callable[[str], None]) -> tuple[list[RegisteredPerson], list[RegisteredPerson], dict[int, str]]:
    """The `people` training people (spare seeds stand in for those whose registration failed) and
    the held-out ones."""
    seeds = options.training_seeds()
    spare = [seeds[-1] + 1 + i for i in range(max(2, int(MAX_FAILED_FRACTION * options.people)))]
    people, failed = register_people(frank_path, assets, options, seeds, options.frames, work, say)
    while len([s for s in seeds if s in people]) < options.people and spare:
        missing = options.people - len([s for s in seeds if s in people])
        extra, spare = spare[:missing], spare[missing:]
        seeds = seeds + extra
        got, bad = register_people(frank_path, assets, options, extra, options.frames, work, say)
        people.update(got)
        failed.update(bad)
    train = [people[s] for s in seeds if s in people][:options.people]
    if len(train) < options.people or len(failed) > MAX_FAILED_FRACTION * options.people:
        first = next(iter(failed.values()), "")
        raise RegistrationError(f"{len(failed)} of the training people could not be registered; the first: {first}")
    held, held_failed = register_people(frank_path, assets, options, options.heldout_seeds(), options.heldout_frames,
                                        work, say)
    failed.update(held_failed)
    return train, [held[s] for s in options.heldout_seeds() if s in held], failed


# ---- 2. identity ----------------------------------------------------------------------------
def identity_space(train: list[RegisteredPerson], held: list[RegisteredPerson], k: int) -> tuple[IdentityPCA, dict]:
    """The PCA of the training people, and the held-out people's mean vertex error against K."""
    pca = fit_identity_pca(np.stack([p.rest for p in train]), np.stack([p.joints for p in train]), k)
    report = {"explained_variance": [float(v) for v in pca.explained_variance],
              "std_m": [float(v) for v in pca.std], "training_people": len(train)}
    if held:
        v, j = np.stack([p.rest for p in held]), np.stack([p.joints for p in held])
        errors = {}
        for kk in [x for x in HELDOUT_KS if x <= k] + ([k] if k not in HELDOUT_KS else []):
            sub = IdentityPCA(pca.mean_vertices, pca.mean_joints, pca.vertex_basis[..., :kk], pca.joint_basis[..., :kk],
                              pca.explained_variance[:kk], pca.std[:kk])
            errors[str(kk)] = float(sub.mean_vertex_error(v, j).mean()) if kk else \
                float(np.linalg.norm(v - pca.mean_vertices, axis=-1).mean())
        report["heldout_people"] = len(held)
        report["heldout_mean_vertex_error_m"] = errors
    return pca, report


# ---- 3. keypoint regressors -----------------------------------------------------------------
def _joints_of(adam: AdamModel) -> list[frozenset]:
    return skinning_joints(adam.lbs.skin_indptr, adam.lbs.skin_joints, adam.lbs.skin_weights)


def studio_regressors(adam: AdamModel, train: list[RegisteredPerson], skip: set[str]) -> tuple[dict, list[dict]]:
    """The conventions the real detectors do not teach, from the registered meshes and the studio's
    detections (the true skin's keypoints, with noise)."""
    meshes = np.concatenate([p.posed for p in train])
    targets = {c: np.concatenate([p.keypoints[c] for p in train]) for c in train[0].keypoints}
    conventions = {c: GROUPS.get(c, adam.keypoint_info[c]["group"]) for c in adam.keypoint_regressors if c not in skip}
    regs, reports = learn_all(conventions, adam.keypoint_regressors, meshes, targets, adam.lbs.vertices,
                              _joints_of(adam), adam.skin_vertices)
    return regs, [dict(r.as_dict(), source="studio") for r in reports]


def real_regressors(adam_path: Path, real_data: Path, rounds: int, frank: FrankModel, tmpl: AdamTemplate,
                    pca: IdentityPCA, regressors: dict, meta: dict, work: Path,
                    say: Callable[[str], None]) -> tuple[dict, list[dict]]:
    """Each real capture's conventions from fits of its first 70 % of frames, `rounds` times over
    (fit with what was learned, learn again)."""
    reports = []
    captures = [(cap, read_real_capture(real_data, cap)) for cap in REAL_CAPTURES]
    path = adam_path
    for r in range(rounds):
        adam = AdamModel.load(path)
        for cap, people in captures:
            ids = people.frame_ids()
            train = ids[:training_frames(ids)]
            fits = fit_people(adam, people, train)
            targets = stacked_targets(fits, cap.learn)
            learned, reps = learn_all({c: GROUPS[c] for c in cap.learn}, adam.keypoint_regressors,
                                      np.stack(fits.vertices), targets, adam.lbs.vertices, _joints_of(adam),
                                      adam.skin_vertices)
            regressors.update(learned)
            for rep in reps:
                reports.append(dict(rep.as_dict(), source=cap.name, round=r, train_frames=len(train)))
                say(f"  {cap.name} round {r + 1}: {rep.convention} {rep.before_m * 1e3:.1f} -> "
                    f"{rep.after_m * 1e3:.1f} mm over {rep.frames} fits")
        path = work / f"adam_round{r + 1}.tcm"
        assemble_adam(frank, tmpl, pca, regressors, meta).save(path)
    return regressors, reports


# ---- the build -------------------------------------------------------------------------------
def adam_folder(frank_path: Path, options: AdamOptions, real: str) -> Path:
    return Path(frank_path).parent / "adam" / options.key(file_sha256(Path(frank_path)), real)


def _finished(out: Path) -> bool:
    try:
        json.loads((out / REPORT).read_text())
    except (OSError, ValueError):
        return False
    return (out / ADAM_FILE).is_file()


def build_adam(frank_path: os.PathLike, options: Optional[AdamOptions] = None, real_data: Optional[os.PathLike] = None,
               assets: Optional[str] = None, out_dir: Optional[os.PathLike] = None, force: bool = False,
               progress: bool = True) -> Path:
    """Build (or reuse) adam.tcm from the Frank at `frank_path`; returns its path. `real_data`: the
    folder of the real captures (None: studio detections teach every convention)."""
    options = options or AdamOptions()
    t0 = time.perf_counter()
    say = _say(progress, t0)
    frank_path = Path(frank_path)
    real_root = Path(real_data) if real_data is not None else None
    real = real_data_digest(real_root)
    out = Path(out_dir) if out_dir else adam_folder(frank_path, options, real)
    if not force and _finished(out):
        check_adam_source(out / ADAM_FILE, frank_path)
        say(f"cached in {out}")
        return out / ADAM_FILE
    work = out / "work"
    work.mkdir(parents=True, exist_ok=True)
    (out / REPORT).unlink(missing_ok=True)
    say(f"building into {out} from {frank_path}")
    frank = FrankModel.load(frank_path)
    tmpl = adam_template(frank)
    train, held, failed = training_people(frank_path, assets, options, work, say)
    pca, identity_report = identity_space(train, held, options.components)
    say(f"identity: {options.components} components from {len(train)} people; held-out error "
        + ", ".join(f"K={k} {v * 1e3:.1f} mm" for k, v in identity_report.get("heldout_mean_vertex_error_m", {}).items()))
    meta = adam_metadata(frank, frank_path, options, real, train, identity_report)
    base = work / "adam_handbuilt.tcm"
    assemble_adam(frank, tmpl, pca, {}, meta).save(base)
    real_learned = set(learnable()) if real_root is not None else set()
    regressors, reports = studio_regressors(AdamModel.load(base), train, real_learned)
    say("studio regressors: " + ", ".join(f"{r['convention']} {r['before_mm']:.1f} -> {r['after_mm']:.1f} mm"
                                          for r in reports))
    if real_root is not None and options.regression_rounds > 0:
        assemble_adam(frank, tmpl, pca, regressors, meta).save(work / "adam_studio.tcm")
        regressors, real_reports = real_regressors(work / "adam_studio.tcm", real_root, options.regression_rounds,
                                                   frank, tmpl, pca, regressors, meta, work, say)
        reports += real_reports
    meta["adam"]["regressors"] = {c: ("studio" if c not in real_learned or real_root is None else learnable()[c])
                                  for c in frank.keypoint_regressors}
    adam = assemble_adam(frank, tmpl, pca, regressors, meta)
    adam.save(out / ADAM_FILE)
    report = {"options": options.as_dict(), "frank": str(frank_path), "frank_sha256": meta["adam"]["frank_sha256"],
              "real_data": str(real_root) if real_root else None, "real_data_sha256": real,
              "revision": ADAM_REVISION, "generator": f"totalcapture {__version__}",
              "people": [_person_report(p) for p in train], "heldout": [_person_report(p) for p in held],
              "failed": {str(k): v for k, v in failed.items()}, "identity": identity_report,
              "regression": reports, "seconds": time.perf_counter() - t0}
    write_text(out / REPORT, json.dumps(report, indent=1))
    say(f"wrote {out / ADAM_FILE} ({(out / ADAM_FILE).stat().st_size / 1e6:.1f} MB) in {report['seconds']:.0f} s")
    return out / ADAM_FILE


def _person_report(p: RegisteredPerson) -> dict:
    return {"seed": p.seed, "garments": p.garments, "frames": p.stats}


def adam_metadata(frank: FrankModel, frank_path: Path, options: AdamOptions, real: str,
                  train: list[RegisteredPerson], identity_report: dict) -> dict:
    """The manifest's record of where this Adam comes from (its Frank, the options, the data)."""
    return {"source": frank.metadata.get("source"), "generator": f"totalcapture {__version__}",
            "build_options": {**(frank.metadata.get("build_options") or {}), "adam_revision": ADAM_REVISION},
            "identity": {"training_samples": len(train), "seed": options.seed},
            "adam": {"frank_sha256": file_sha256(frank_path), "options": options.as_dict(), "real_data_sha256": real,
                     "training_people": [p.seed for p in train],
                     "heldout_mean_vertex_error_m": identity_report.get("heldout_mean_vertex_error_m", {})}}

"""Adam's figures (issue 20; docs/adam.md): registration, identity space, detection-target
regression on the real captures, noiseless synthetic fits, speed and the build.

    PYTHONPATH=python python bench/bench_adam.py [--adam PATH|build] [--sections ...] [--frames 30] [--json OUT]

Sections (comma-separated, default all):
  registration  from the build report beside adam.tcm: mean distance of the displaced training
                meshes to their clouds (the person's points before and after the sensor noise, and
                the noise floor: the noisy points' distance to the true surface), folded triangles,
                and the seams: the registered mesh is one surface (its open edges are the
                template's, none on the neck or wrist rings) where Frank's fits had seam gaps
  identity      held-out people reconstructed at K components (mean vertex error against K)
  regression    both real captures fitted frame after frame with Frank, with Adam and its
                hand-built regressors (Frank's tables) and with Adam and the learned ones: mean
                keypoint residual (fitted keypoint to triangulated detection) over the held-out
                frames (pose2sim 70-99, caliscope 187-266), and its reduction
  synthetic     --frames noiseless synthetic frames drawn from Adam itself (all keypoints): MPJPE
  speed         cold keypoint fits of Adam and Frank on the same noisy frames, interleaved: wall and
                CPU-time medians and their ratios (the CPU ratio holds on a busy machine)
  build         the build's wall time from its report
"""
from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path
from typing import Optional

import numpy as np

ALL = ["body25", "hand21_left", "hand21_right", "face70"]
SECTIONS = ("registration", "identity", "regression", "synthetic", "speed", "build")


def load_models(adam_arg: str):
    from totalcapture.adam.build import build_adam
    from totalcapture.adam.real_captures import default_real_data
    from totalcapture.model.adam_model import AdamModel
    from totalcapture.model.builder.build import build_models
    from totalcapture.model.frank_model import FrankModel
    frank_path = build_models(progress=False)["frank"]
    path = build_adam(frank_path, real_data=default_real_data()) if adam_arg == "build" else Path(adam_arg)
    return FrankModel.load(frank_path), AdamModel.load(path), Path(path)


def build_report(adam_path: Path) -> dict:
    return json.loads((adam_path.parent / "adam_report.json").read_text())


def open_edges(faces: np.ndarray) -> np.ndarray:
    """(E, 2) edges used by one triangle only."""
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    uniq, counts = np.unique(e, axis=0, return_counts=True)
    return uniq[counts == 1]


def registration(frank, adam, adam_path: Path) -> dict:
    rep = build_report(adam_path)
    frames = [f for p in rep["people"] for f in p["frames"]]
    skirt = np.array([("skirt" in p["garments"]) for p in rep["people"] for _ in p["frames"]])
    figures = {}
    for key in ("cloud_clean_m", "cloud_noisy_m", "mesh_clean_m", "mesh_noisy_m", "noise_floor_m"):
        v = np.array([f[key] for f in frames]) * 1e3
        figures[key.replace("_m", "_mm")] = {"all": float(v.mean()), "no_skirt": float(v[~skirt].mean()),
                                              "skirt": float(v[skirt].mean()) if skirt.any() else None}
    seam_vertices = np.unique(np.concatenate([b for b, _ in frank.seams.values()]))
    edges = open_edges(adam.faces[(adam.faces < adam.skin_vertices).all(axis=1)])
    gaps = [np.concatenate(list(frank.seam_gaps(np.asarray(p)).values())) for p in
            [np.asarray(x) for x in _frank_fit_params(adam_path, rep)]]
    return {"frames": len(frames), "skirt_frames": int(skirt.sum()), **figures,
            "flipped_triangles": int(sum(f["flipped_triangles"] for f in frames)),
            "observed_fraction": float(np.mean([f["observed_fraction"] for f in frames])),
            "open_edges": int(len(edges)), "open_edges_on_seam_rings": int(np.isin(edges, seam_vertices).any(axis=1).sum()),
            "frank_seam_gap_mean_mm": float(np.mean(np.concatenate(gaps)) * 1e3) if gaps else None,
            "frank_seam_gap_max_mm": float(np.max(np.concatenate(gaps)) * 1e3) if gaps else None,
            "failed": rep.get("failed", {})}


def _frank_fit_params(adam_path: Path, rep: dict) -> list[np.ndarray]:
    """Frank's registration fits of the training people (from the work folder)."""
    from totalcapture.adam.person import RegisteredPerson
    out = []
    for p in rep["people"]:
        path = adam_path.parent / "work" / f"person_{p['seed']}.npz"
        if path.is_file():
            out.extend(RegisteredPerson.load(path).frank_params)
    return out


def identity(adam_path: Path) -> dict:
    rep = build_report(adam_path)["identity"]
    return {"training_people": rep["training_people"], "heldout_people": rep.get("heldout_people"),
            "heldout_mean_vertex_error_mm": {k: v * 1e3 for k, v in rep.get("heldout_mean_vertex_error_m", {}).items()},
            "explained_variance_kept": float(np.sum(rep["explained_variance"]))}


def with_frank_regressors(frank, adam, folder: Path):
    """Adam with Frank's hand-built keypoint tables, in a file (the C++ fitter loads it)."""
    from dataclasses import replace as dc_replace
    from totalcapture.model.adam_model import AdamModel
    path = folder / "adam_handbuilt.tcm"
    dc_replace(adam, keypoint_regressors={c: tuple(np.asarray(a) for a in r) for c, r in frank.keypoint_regressors.items()},
               metadata={k: v for k, v in adam.metadata.items() if k != "path"}).save(path)
    return AdamModel.load(path)


def regression(frank, adam) -> dict:
    from totalcapture.adam.real_captures import (REAL_CAPTURES, default_real_data, fit_people, mean_residual,
                                                 read_real_capture, training_frames)
    root = default_real_data()
    if root is None:
        return {"skipped": "no real captures (../shared/data/real or $TOTALCAPTURE_REAL_DATA)"}
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        handbuilt = with_frank_regressors(frank, adam, Path(tmp))
        for cap in REAL_CAPTURES:
            people = read_real_capture(root, cap)
            ids = people.frame_ids()
            held = set(ids[training_frames(ids):])
            entry = {"heldout_frames": [min(held), max(held)], "learned_conventions": list(cap.learn)}
            for name, model in (("frank", frank), ("adam_handbuilt", handbuilt), ("adam_learned", adam)):
                fits = fit_people(model, people, keep_vertices=False)
                entry[name] = {c: v * 1e3 for c, v in mean_residual(fits, held).items()}
                entry[name]["failed"] = fits.failed
            base, new = entry["adam_handbuilt"]["all"], entry["adam_learned"]["all"]
            entry["reduction_vs_adam_handbuilt"] = 1 - new / base
            entry["reduction_vs_frank"] = 1 - new / entry["frank"]["all"]
            out[cap.name] = entry
            print(cap.name, json.dumps(entry), flush=True)
    return out


def synthetic(adam, frames: int) -> dict:
    from totalcapture.fitting import FitError, fit_frame
    from totalcapture.model.keypoint_regressors import regress
    from totalcapture.synthetic.pose_sampler import SamplerOptions, sample_params
    errors, refused = [], []
    for seed in range(frames):
        x = sample_params(adam, np.random.default_rng([seed, 3]), SamplerOptions(identity_sd=1.0))
        v = adam.forward(x)
        clean = {c: regress(adam.keypoint_regressors[c], v) for c in ALL}
        kp = {c: np.concatenate([k, np.ones((len(k), 1))], axis=1) for c, k in clean.items()}
        try:
            r = fit_frame(adam, kp)
        except FitError as e:
            refused.append(f"seed {seed}: {e}")
            continue
        errors.append(np.mean(np.concatenate([np.linalg.norm(r.keypoints[c] - clean[c], axis=1) for c in ALL])))
    return {"frames": frames, "mpjpe_mm": float(np.mean(errors) * 1e3), "max_frame_mm": float(np.max(errors) * 1e3),
            "refused": refused}


def speed(frank, adam, frames: int) -> dict:
    """Wall and CPU medians (the fits run on one thread: its CPU time holds on a busy machine)."""
    from totalcapture.fitting import fit_frame
    from totalcapture.synthetic.frames import make_frame
    sets = [make_frame(frank, seed, ALL) for seed in range(frames)]
    wall = {"frank": [], "adam": []}
    cpu = {"frank": [], "adam": []}
    for _ in range(2):                       # interleaved, twice: caches warm for both
        for f in sets:
            kp = {c: f.keypoints[c] for c in ALL}
            for name, model in (("frank", frank), ("adam", adam)):
                t0, c0 = time.perf_counter(), time.thread_time()
                fit_frame(model, kp)
                wall[name].append(time.perf_counter() - t0)
                cpu[name].append(time.thread_time() - c0)
    med = {k: float(np.median(v[len(sets):]) * 1e3) for k, v in wall.items()}
    med_cpu = {k: float(np.median(v[len(sets):]) * 1e3) for k, v in cpu.items()}
    return {"frames": frames, "frank_median_ms": med["frank"], "adam_median_ms": med["adam"],
            "ratio": med["adam"] / med["frank"], "frank_cpu_median_ms": med_cpu["frank"],
            "adam_cpu_median_ms": med_cpu["adam"], "cpu_ratio": med_cpu["adam"] / med_cpu["frank"]}


def build(adam_path: Path) -> dict:
    rep = build_report(adam_path)
    return {"seconds": rep["seconds"], "people": len(rep["people"]), "frames": sum(len(p["frames"]) for p in rep["people"]),
            "workers": rep["options"]["workers"]}


def main(argv: Optional[list[str]] = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--adam", default="build", metavar="PATH|build", help="adam.tcm (default: the one model build makes)")
    ap.add_argument("--sections", default=",".join(SECTIONS))
    ap.add_argument("--frames", type=int, default=30, help="synthetic and speed frames")
    ap.add_argument("--json", type=Path, help="also write the figures here")
    args = ap.parse_args(argv)
    sections = args.sections.split(",")
    unknown = [s for s in sections if s not in SECTIONS]
    if unknown:
        ap.error(f"--sections: unknown {unknown}; known: {', '.join(SECTIONS)}")
    frank, adam, path = load_models(args.adam)
    out = {"adam": str(path)}
    runs = {"registration": lambda: registration(frank, adam, path), "identity": lambda: identity(path),
            "regression": lambda: regression(frank, adam), "synthetic": lambda: synthetic(adam, args.frames),
            "speed": lambda: speed(frank, adam, args.frames), "build": lambda: build(path)}
    for s in sections:
        out[s] = runs[s]()
        print(s, json.dumps(out[s]), flush=True)
    if args.json:
        args.json.write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()

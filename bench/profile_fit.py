"""Profile of issue 22: where a cold fit, a warm fit and an ICP fit from 100k points spend their time.

    python bench/profile_fit.py prepare --data /tmp/profile.npz [--frames 3]
    python bench/profile_fit.py time --data /tmp/profile.npz [--repeats 5]
    valgrind --tool=callgrind --dump-after='*bind_frank_model*' --callgrind-out-file=cg.cold \
        python bench/profile_fit.py run --data /tmp/profile.npz --kind cold
    python bench/profile_fit.py report cg.cold.N ...     # the parts of the second pass

`prepare` writes the frames once (bench_fit's cold and warm frames, bench_icp's studio frames and
clouds) so that the profiled process only loads them and fits. `time` runs every kind with
per-stage and per-phase wall times from the fits' own reports, each in units of the machine
reference of bench_fit (one whole-mesh C++ forward, timed in the same run). `run` fits one kind
twice (the first pass fills the model's caches; with --dump-after each call into the
bindings is one part, its Python around the call included); `report` turns callgrind files into the instruction counts per phase (inclusive
counts of the functions that bound each phase; docs/speed.md).
"""
from __future__ import annotations

import argparse
import json
import re
import subprocess
import time
from pathlib import Path

import numpy as np

ALL = ["body25", "hand21_left", "hand21_right", "face70"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mode", choices=("prepare", "time", "run", "report"))
    ap.add_argument("files", nargs="*", help="report: callgrind output files")
    ap.add_argument("--data", type=Path, default=Path("/tmp/profile_fit.npz"))
    ap.add_argument("--frames", type=int, default=3)
    ap.add_argument("--kind", choices=("cold", "warm", "icp", "mesh"), default="cold")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--points", type=int, default=100_000)
    args = ap.parse_args()
    if args.mode == "prepare":
        prepare(args.data, args.frames)
    elif args.mode == "time":
        time_kinds(args.data, args.repeats, args.points)
    elif args.mode == "run":
        run_kind(args.data, args.kind, args.points)
    else:
        report(args.files)


def _model():
    from totalcapture.model.builder.build import build_models
    from totalcapture.model.frank_model import FrankModel
    return FrankModel.load(build_models(progress=False)["frank"])


def prepare(path: Path, frames: int) -> None:
    from totalcapture.assets.source import open_assets
    from totalcapture.fitting import fit_frame
    from totalcapture.model.builder.asset_context import AssetContext
    from totalcapture.model.keypoint_regressors import keypoint_regressors, regress
    from totalcapture.studio.capture import CaptureOptions, Studio
    from totalcapture.studio.ground_truth import make_person
    from totalcapture.synthetic.frames import make_frame
    model = _model()
    ctx = AssetContext(open_assets())
    regs = keypoint_regressors(model)
    data: dict[str, np.ndarray] = {}
    for seed in range(frames):
        f = make_frame(model, seed, ALL, missing=0.1, ctx=ctx)
        for c in ALL:
            data[f"cold{seed}_{c}"] = f.keypoints[c]
        data[f"truth{seed}"] = f.params
        r = fit_frame(model, {c: f.keypoints[c] for c in ALL})
        data[f"warm{seed}_initial"] = r.params
        rng = np.random.default_rng(1000 + seed)                 # bench_fit's next frame
        x = f.params.copy()
        for b in model.blocks:
            if b["name"].endswith("pose"):
                x[model.block(b["name"])] += rng.normal(scale=np.radians(2), size=b["size"])
        x[model.block("translation")] += [0.02, 0.0, 0.0]
        v = model.forward(x)
        for c in ALL:
            clean = regress(regs[c], v)
            sigma = {"body25": 0.01, "face70": 0.002}.get(c, 0.005)
            data[f"warm{seed}_{c}"] = np.concatenate([clean + rng.normal(scale=sigma, size=clean.shape),
                                                      np.ones((len(clean), 1))], axis=1)
        person = make_person(model, ctx, seed)                    # bench_icp's studio frame
        cap = Studio.default().capture(person, seed, CaptureOptions(colour_images=False, depth_colour=False))
        rng = np.random.default_rng(seed)
        sig = {"body25": 0.01, "face70": 0.002}
        for c in ALL:
            k = person.keypoints[c]
            data[f"icp{seed}_{c}"] = np.concatenate([k + rng.normal(scale=sig.get(c, 0.005), size=k.shape),
                                                     np.ones((len(k), 1))], axis=1)
        data[f"icp{seed}_initial"] = fit_frame(model, {c: data[f"icp{seed}_{c}"] for c in ALL}).params
        cloud = cap.merged
        data[f"icp{seed}_points"] = cloud.points
        if cloud.normals is not None:
            data[f"icp{seed}_normals"] = cloud.normals
        data[f"icp{seed}_centres"] = np.asarray(cloud.sensor_centre)
        data[f"icp{seed}_sensor"] = np.asarray(cloud.sensor_index)
    data["frames"] = np.array(frames)
    np.savez(path, **data)
    print(f"wrote {path}")


def _cloud(d, seed: int):
    from totalcapture.pointcloud.cloud import PointCloud
    return PointCloud(points=d[f"icp{seed}_points"], normals=d.get(f"icp{seed}_normals"),
                      sensor_centre=d[f"icp{seed}_centres"], sensor_index=d[f"icp{seed}_sensor"], source="profile")


def _fit(model, d, kind: str, seed: int, points: int):
    from totalcapture.fitting import FitOptions, IcpOptions, fit_frame
    kp = {c: d[f"{kind}{seed}_{c}"] for c in ALL}
    if kind == "cold":
        return fit_frame(model, kp)
    if kind == "warm":
        return fit_frame(model, kp, FitOptions(warm_start=True), initial=d[f"warm{seed}_initial"])
    return fit_frame(model, kp, FitOptions(warm_start=True, icp=IcpOptions(max_cloud_points=points)),
                     initial=d[f"icp{seed}_initial"], cloud=_cloud(d, seed))


def run_kind(path: Path, kind: str, points: int) -> None:
    """Fit every frame of one kind once (what callgrind records); `mesh` poses the whole mesh at
    each cold fit's identity, as result.vertices does."""
    model = _model()
    d = dict(np.load(path))
    from totalcapture.fitting.frame_fit import _core_of
    core = _core_of(model)
    for _ in range(2):            # a pass to fill the model's caches, then the one to read
        for seed in range(int(d["frames"])):
            if kind == "mesh":
                core.forward(d[f"truth{seed}"])
            else:
                _fit(model, d, kind, seed, points)


def time_kinds(path: Path, repeats: int, points: int) -> None:
    """Wall times per stage and phase, in machine references (one whole-mesh C++ forward)."""
    model = _model()
    d = dict(np.load(path))
    frames = int(d["frames"])
    _fit(model, d, "cold", 0, points)                             # loads the C++ model
    core = model._core_model
    rows: dict[str, list[dict]] = {"cold": [], "warm": [], "icp": []}
    reference, mesh = [], []
    for _ in range(repeats):
        for seed in range(frames):
            for kind in rows:
                t = time.perf_counter()
                r = _fit(model, d, kind, seed, points)
                total = time.perf_counter() - t
                t = time.perf_counter()
                r.vertices
                mesh.append(time.perf_counter() - t)
                rows[kind].append(_phases(r, total))
                for _ in range(10):
                    t = time.perf_counter()
                    core.forward(d[f"truth{seed}"])
                    reference.append(time.perf_counter() - t)
    ref = float(np.median(reference))
    out = {"machine_reference_ms": ref * 1e3, "whole_mesh_after_fit_ms": float(np.median(mesh) * 1e3)}
    for kind, rs in rows.items():
        keys = sorted({k for r in rs for k in r})
        med = {k: float(np.median([r.get(k, 0.0) for r in rs])) for k in keys}
        out[kind] = {k: {"ms": round(v * 1e3, 3), "references": round(v / ref, 2)} if not k.endswith("iterations")
                     else v for k, v in med.items()}
    print(json.dumps(out, indent=1))


def _phases(r, total: float) -> dict:
    """A fit's own report: per stage (seconds, iterations, residual / Jacobian / linear solve
    inside Ceres), the C++ total, what lies outside the stages and outside C++ (bindings, Python)."""
    ph: dict[str, float] = {"total": total, "cpp_total": r.seconds}
    stages = [s for s in r.stages if not s["skipped"]]
    for s in stages:
        name = s["name"]
        ph[f"stage_{name}"] = ph.get(f"stage_{name}", 0.0) + s["seconds"]
        ph[f"stage_{name}_iterations"] = ph.get(f"stage_{name}_iterations", 0) + s["iterations"]
        for k in ("residual", "jacobian", "linear_solver"):
            ph[f"all_stages_{k}"] = ph.get(f"all_stages_{k}", 0.0) + s[f"{k}_seconds"]
    ph["all_stages"] = sum(s["seconds"] for s in r.stages)
    ph["all_stages_other"] = ph["all_stages"] - sum(ph.get(f"all_stages_{k}", 0.0)
                                                    for k in ("residual", "jacobian", "linear_solver"))
    ph["cpp_outside_stages"] = r.seconds - ph["all_stages"]
    ph["bindings_and_python"] = total - r.seconds
    if r.icp:
        for k in ("kd_tree", "query", "solve"):
            ph[f"icp_{k}"] = r.icp[f"{k}_seconds"]
    return ph


# Phases of callgrind's inclusive counts: a label and the functions (name prefixes) that bound it.
PHASES = [
    ("part (one fit and the Python around it)", ["PROGRAM TOTALS"]),
    ("bindings call (argument conversion + C++ fit)", ["tc::bindings::bind_frank_model(pybind11::module_&)::{lambda(std::shared_ptr<tc::FrankModel>, pybind11::list"]),
    ("C++ fit", ["tc::fit_frank_icp(", "tc::fit_frank("]),
    ("  FrameSolver::solve (every stage)", ["tc::FrameSolver::solve("]),
    ("    ceres::Solve", ["ceres::Solve("]),
    ("      residuals + Jacobians (Ceres evaluator)", ["ceres::internal::ProgramEvaluator<ceres::internal::BlockEvaluatePreparer",
                                                   "ceres::internal::ProgramEvaluator<ceres::internal::ScratchEvaluatePreparer"]),
    ("        skinning + its Jacobian (evaluate_columns)", ["tc::FrankModel::evaluate_columns("]),
    ("      linear solves", ["ceres::internal::SchurComplementSolver::SolveImpl(", "ceres::internal::SparseNormalCholeskySolver::SolveImpl(",
                             "ceres::internal::DenseNormalCholeskySolver::SolveImpl(", "ceres::internal::DenseQRSolver::SolveImpl("]),
    ("    problem pieces (make_pieces, column masks)", ["tc::make_pieces("]),
    ("zero fills (memset, anywhere)", ["./string/../sysdeps/x86_64/multiarch/memset"]),
    ("ICP: cloud from Python (bindings)", ["tc::bindings::point_cloud("]),
    ("ICP: cloud checks", ["tc::PointCloud::check("]),
    ("ICP: cloud preparation (crop, floor, subsample)", ["tc::prepare_cloud("]),
    ("ICP: kd-tree builds (cloud once, model per search)", ["tc::KdTree::KdTree("]),
    ("ICP: kd-tree queries (all)", ["tc::KdTree::knn("]),
    ("ICP: reverse pairs (model tree, pool queries)", ["tc::(anonymous namespace)::add_reverse_pairs("]),
    ("ICP: cloud normals", ["tc::CloudNormals::compute(", "tc::CloudNormals::prepare("]),
    ("whole mesh (FrankModel::evaluate, all vertices)", ["tc::FrankModel::evaluate("]),
]


def _inclusive(path: str) -> dict[str, int]:
    out = subprocess.run(["callgrind_annotate", "--inclusive=yes", "--threshold=100", path],
                         capture_output=True, text=True, check=True).stdout
    counts: dict[str, int] = {}
    for line in out.splitlines():
        m = re.match(r"^\s*([\d,]+)\s+\(\s*[\d.]+%\)\s+(.*)$", line)
        if m is None:
            continue
        name = m.group(2).split(" [")[0]
        name = name.split(":", 1)[1] if name.startswith("???:") else name
        counts[name] = max(counts.get(name, 0), int(m.group(1).replace(",", "")))
    return counts


def report(files: list[str]) -> None:
    """Millions of instructions per phase, the median over the given parts (one fit each)."""
    per_file = [_inclusive(f) for f in files]
    print(f"median over {len(files)} parts: " + " ".join(files))
    for label, keys in PHASES:
        values = []
        for counts in per_file:
            # Per prefix its largest entry (a function's other entries are nested calls or recursion).
            hits = [max([c for name, c in counts.items() if name.startswith(k)], default=0) for k in keys]
            values.append(max(hits) if label == "C++ fit" else sum(hits))
        v = float(np.median(values))
        if v:
            print(f"  {label:52s} {v / 1e6:9.1f} M")


if __name__ == "__main__":
    main()

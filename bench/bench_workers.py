"""Benchmark of issue 22 item 3: a capture's frames fitted by 1 and by N worker processes.

    python bench/bench_workers.py [--data ../shared/data/real] [--workers 2] [--repeats 2]

pose2sim_balancing (100 frames, 2 people) is read and triangulated once; then the fit of every
frame (`fit_capture`, files written, no meshes) runs alternately with 1 worker and with N
workers over the same N segments, so both write the same fits (checked here, bit for bit), and
once without segments (the sequential run, to say how much a segment's cold start changes).
Prints the wall and CPU seconds of each and the same-run ratio: on a shared machine two workers
only run side by side when two cores are free (the load average is printed too).
"""
from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=Path(__file__).resolve().parents[1].parent / "shared/data/real")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args()
    from totalcapture.fitting import FitOptions
    from totalcapture.model.builder.build import build_models
    from totalcapture.model.frank_model import FrankModel
    from totalcapture.pipeline.fit_capture import CaptureFitOptions, fit_capture
    from totalcapture.pipeline.run_capture import read_capture
    model = FrankModel.load(build_models(progress=False)["frank"])
    p2s = args.data / "pose2sim_balancing"
    capture = read_capture(calibration=str(p2s / "Calib_qualisys.toml"), detections=str(p2s / "pose"),
                           layout="body25b", progress=False)
    segment = -(-len(capture.people) // args.workers)
    times: dict[str, list[float]] = {"one": [], "many": [], "sequential": []}
    cpu: dict[str, list[dict]] = {"one": [], "many": [], "sequential": []}   # CPU seconds
    with tempfile.TemporaryDirectory() as tmp:
        def run(name: str, workers: int, segment_frames: int) -> Path:
            out = Path(tmp) / name
            opts = CaptureFitOptions(fit=FitOptions(num_threads=1), write_meshes=False, progress=False, resume=False,
                                     workers=workers, segment_frames=segment_frames)
            t, c = time.perf_counter(), os.times()
            fit_capture(model, capture.people, out, opts)
            times[name].append(time.perf_counter() - t)
            e = os.times()
            cpu[name].append({"this_process": round(e.user + e.system - c.user - c.system, 2),
                              "workers": round(e.children_user + e.children_system - c.children_user - c.children_system, 2)})
            return out
        for _ in range(args.repeats):
            one = run("one", 1, segment)
            many = run("many", args.workers, segment)
        seq = run("sequential", 1, 0)
        fits = sorted(p.name for p in (one / "fits").glob("*.json"))
        same = all(_fit(one / "fits" / n) == _fit(many / "fits" / n) for n in fits)
        cut = [n for n in fits if _fit(one / "fits" / n) != _fit(seq / "fits" / n)]
        moved = [np.abs(_vertices(model, one / "fits" / n) - _vertices(model, seq / "fits" / n)).max() for n in cut]
    med = {k: float(np.median(v)) for k, v in times.items()}
    print(json.dumps({
        "frames": len(capture.people), "fits": len(fits), "workers": args.workers, "segment_frames": segment,
        "one_worker_s": times["one"], "workers_s": times["many"], "sequential_s": times["sequential"],
        "cpu_s": cpu,
        "load_average_1min": os.getloadavg()[0],
        "speedup_same_segments": med["one"] / med["many"],
        # With N free cores: the parent's own CPU, then the workers' CPU shared out N ways.
        "speedup_with_free_cores": float(np.median([
            (o["this_process"] + o["workers"]) / (m["this_process"] + m["workers"] / args.workers)
            for o, m in zip(cpu["one"], cpu["many"])])),
        "identical_to_one_worker": same,
        "fits_differing_from_unsegmented": len(cut),
        "largest_vertex_move_vs_unsegmented_mm": float(max(moved) * 1e3) if moved else 0.0,
    }, indent=1))


def _fit(path: Path) -> tuple:
    d = json.loads(path.read_text())
    return json.dumps(d["parameters"], sort_keys=True), json.dumps(d["keypoints"], sort_keys=True)


def _vertices(model, path: Path) -> np.ndarray:
    from totalcapture.pipeline.run_folder import params_from_fit
    return model.forward(params_from_fit(model, json.loads(path.read_text())))


if __name__ == "__main__":
    main()

"""Benchmark: `totalcapture export` and `totalcapture report` on a synthetic 1000-frame run.

    python bench/bench_export.py [--frames 1000] [--people 1] [--keep DIR]

Writes a synthetic run folder (synthetic/run_folder.py: real fit-result files of smooth motion,
not timed), then times each command as a user runs it (a fresh process: imports, model load,
reading the run, writing) for glb, bvh, npz and the report. Goals (issue 21): export <= 10 s,
report <= 30 s for 1000 frames. Results go to BENCHMARKS.md by hand with the machine noted.
"""
from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def timed(cmd: list[str]) -> float:
    t = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=1000)
    ap.add_argument("--people", type=int, default=1)
    ap.add_argument("--keep", type=Path, help="write the run here and keep it (default: a temporary folder)")
    args = ap.parse_args()
    from totalcapture.model.builder.build import build_models
    from totalcapture.model.frank_model import FrankModel
    from totalcapture.synthetic.run_folder import write_synthetic_run
    model = FrankModel.load(build_models(progress=False)["frank"])
    root = args.keep or Path(tempfile.mkdtemp(prefix="bench_export_"))
    run = root / "run"
    t = time.perf_counter()
    failed = [(f, 0) for f in range(100, args.frames, 250)]
    write_synthetic_run(model, run, args.frames, people=tuple(range(args.people)), failed=failed)
    print(f"synthetic run: {args.frames} frames x {args.people} people in {time.perf_counter() - t:.1f} s "
          f"({run}); machine {platform.processor() or platform.machine()}, {os.cpu_count()} cores")
    cli = [sys.executable, "-m", "totalcapture.cli"]
    for fmt, goal in (("glb", 10), ("bvh", 10), ("npz", 10), ("ply-sequence", None)):
        s = timed(cli + ["export", str(run), "--format", fmt, "--quiet"])
        print(f"export --format {fmt:13s} {s:6.2f} s" + (f"  (goal <= {goal} s)" if goal else ""))
    s = timed(cli + ["report", str(run), "--quiet"])
    size = (run / "report.html").stat().st_size / 1e6
    print(f"report                      {s:6.2f} s  (goal <= 30 s), {size:.1f} MB")
    glb = (run / "export" / "p0.glb").stat().st_size / 1e6
    print(f"p0.glb {glb:.1f} MB, p0.bvh {(run / 'export' / 'p0.bvh').stat().st_size / 1e6:.1f} MB, "
          f"p0.npz {(run / 'export' / 'p0.npz').stat().st_size / 1e6:.1f} MB")


if __name__ == "__main__":
    main()

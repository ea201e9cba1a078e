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
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def timed(cmd: list[str]) -> tuple[float, float]:
    """(wall seconds, CPU seconds of the process): on a shared machine the CPU time says what the
    command costs, the wall time what it took beside the others."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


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
    print(f"load average before: {os.getloadavg()[0]:.1f}")
    for fmt, goal in (("glb", 10), ("bvh", 10), ("npz", 10), ("ply-sequence", None)):
        wall, cpu = timed(cli + ["export", str(run), "--format", fmt, "--quiet"])
        print(f"export --format {fmt:13s} {wall:6.2f} s wall, {cpu:6.2f} s CPU" + (f"  (goal <= {goal} s)" if goal else ""))
    wall, cpu = timed(cli + ["report", str(run), "--quiet"])
    size = (run / "report.html").stat().st_size / 1e6
    print(f"report                      {wall:6.2f} s wall, {cpu:6.2f} s CPU  (goal <= 30 s), {size:.1f} MB")
    print(f"load average after: {os.getloadavg()[0]:.1f}")
    glb = (run / "export" / "p0.glb").stat().st_size / 1e6
    print(f"p0.glb {glb:.1f} MB, p0.bvh {(run / 'export' / 'p0.bvh').stat().st_size / 1e6:.1f} MB, "
          f"p0.npz {(run / 'export' / 'p0.npz').stat().st_size / 1e6:.1f} MB")


if __name__ == "__main__":
    main()

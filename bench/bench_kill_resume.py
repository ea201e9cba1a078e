"""SIGKILL a capture run at random moments, resume it each time, and compare with a run that was
never interrupted.

    python bench/bench_kill_resume.py [--kills 10] [--seed 0] [--data ../shared/data/real] [--frames 0:100]

Runs `totalcapture fit` on pose2sim_balancing (4 cameras, BODY_25B, meshes written) once
without interruption, then again into another folder, killing it with SIGKILL at a random moment
of its run (each start the same command, which resumes) until `--kills` kills have landed in a
running process; a start that finishes before its kill ends a round, and the next round starts in
a fresh folder. Each round's folder is compared with the uninterrupted run: the fit files'
parameters and keypoints (to 1e-9), the frame summaries, the triangulated frames, the meshes
(byte for byte), and it is searched for temporary files of a write cut short, empty files and the
run lock. Prints what differs; exit status 1 when anything does.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

VOLATILE = {"seconds", "seconds_this_run", "seconds_total", "fit_seconds_median", "fit_seconds_total",
            "frames_resumed", "iterations", "check_seconds", "kd_tree_seconds", "query_seconds", "solve_seconds"}


def command(data: Path, out: Path, frames: str) -> list[str]:
    p2s = data / "pose2sim_balancing"
    return [sys.executable, "-m", "totalcapture.cli", "fit", "--calibration", str(p2s / "Calib_qualisys.toml"),
            "--detections", str(p2s / "pose"), "--layout", "body25b", "--frames", frames, "--out", str(out), "--quiet"]


def strip(value):
    """JSON data without the timings (they differ between any two runs)."""
    if isinstance(value, dict):
        return {k: strip(v) for k, v in value.items() if k not in VOLATILE and not k.endswith("_seconds")}
    if isinstance(value, list):
        return [strip(v) for v in value]
    return value


def numbers_close(a, b, tol: float = 1e-9) -> bool:
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(numbers_close(a[k], b[k], tol) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(numbers_close(x, y, tol) for x, y in zip(a, b))
    if isinstance(a, float) or isinstance(b, float):
        if a is None or b is None:
            return a is b
        return abs(a - b) <= tol * max(1.0, abs(a), abs(b))
    return a == b


def compare(ref: Path, run: Path) -> list[str]:
    problems = []
    files_ref = sorted(p.relative_to(ref) for p in ref.rglob("*") if p.is_file())
    files_run = sorted(p.relative_to(run) for p in run.rglob("*") if p.is_file())
    if files_ref != files_run:
        problems.append(f"files differ: only reference {sorted(set(files_ref) - set(files_run))[:5]}, only resumed "
                        f"{sorted(set(files_run) - set(files_ref))[:5]}")
    for rel in sorted(set(files_ref) & set(files_run)):
        a, b = ref / rel, run / rel
        if rel.suffix == ".json":
            da, db = strip(json.loads(a.read_text())), strip(json.loads(b.read_text()))
            if rel.name == "run.json":
                da.pop("out", None), db.pop("out", None)
            if not numbers_close(da, db):
                problems.append(f"{rel}: differs")
        elif a.read_bytes() != b.read_bytes():
            problems.append(f"{rel}: bytes differ")
    for p in run.rglob("*"):
        if ".tmp" in p.name or p.name == ".totalcapture.lock":
            problems.append(f"left behind: {p.relative_to(run)}")
        elif p.is_file() and p.stat().st_size == 0:
            problems.append(f"empty file: {p.relative_to(run)}")
    return problems


def kill_round(cmd: list[str], run: Path, duration: float, kills_left: int, rng: np.random.Generator) -> list[dict]:
    """Start `cmd` into `run` and SIGKILL it at a random moment, again and again, until it finishes
    before its kill or `kills_left` kills have landed; then let it finish."""
    kills = []
    while sum(k["returncode"] == -signal.SIGKILL for k in kills) < kills_left:
        delay = float(rng.uniform(0.2, duration))
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(delay)
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
        proc.wait()
        done = len(list((run / "frames").glob("*.json"))) if (run / "frames").exists() else 0
        temps = [p.name for p in run.rglob("*.tmp*")] if run.exists() else []
        kills.append({"after_s": round(delay, 2), "returncode": proc.returncode, "frames_done": done,
                      "temporary_files": len(temps)})
        print(f"  start {len(kills)}: kill after {delay:.2f} s (exit {proc.returncode}), {done} frames done, "
              f"{len(temps)} temporary files left", flush=True)
        if proc.returncode == 0:                    # finished before the kill: this round is over
            return kills
    final = subprocess.run(cmd, capture_output=True, text=True)
    kills.append({"after_s": None, "returncode": final.returncode, "frames_done": None, "temporary_files": 0})
    print(f"  resumed to the end: exit {final.returncode}", flush=True)
    return kills


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--kills", type=int, default=10, help="SIGKILLs that land in a running run")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--frames", default="0:100")
    ap.add_argument("--data", type=Path, default=Path(__file__).resolve().parents[1].parent / "shared/data/real")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    with tempfile.TemporaryDirectory() as tmp:
        ref = Path(tmp) / "reference"
        t = time.perf_counter()
        subprocess.run(command(args.data, ref, args.frames), check=True)
        duration = time.perf_counter() - t
        print(f"uninterrupted run: {duration:.1f} s", flush=True)
        problems, killed, rounds, failed = [], 0, 0, 0
        while killed < args.kills:
            rounds += 1
            run = Path(tmp) / f"resumed_{rounds}"
            print(f"round {rounds} into a fresh folder", flush=True)
            kills = kill_round(command(args.data, run, args.frames), run, duration, args.kills - killed, rng)
            killed += sum(k["returncode"] == -signal.SIGKILL for k in kills)
            failed += kills[-1]["returncode"] != 0
            problems += [f"round {rounds}: {p}" for p in compare(ref, run)]
            print(f"  after a kill, temporary files were left (to be removed at resume) "
                  f"{sum(k['temporary_files'] > 0 for k in kills)} times", flush=True)
        print(f"{killed} SIGKILLs landed in running runs over {rounds} rounds; every round resumed to the end "
              f"{'with exit 0' if not failed else f'but {failed} failed'}")
        print("outputs equal to the uninterrupted run, nothing left behind" if not problems else
              "DIFFERENCES:\n  " + "\n  ".join(problems[:30]))
        return 1 if problems or failed else 0


if __name__ == "__main__":
    sys.exit(main())

"""The GLB and BVH exports imported by Blender (Debian's blender, background mode) with its own
importers: joint count, frame range, and every joint's world position at a few frames against
ours to 1 mm. Blender turns both files' +Y up back into +Z up, so its world is our world."""
from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from run_fixtures import synthetic_run  # noqa: F401 (fixture)
from totalcapture.export import export_run
from totalcapture.export.motion import read_motion
from totalcapture.export.run_reader import open_run
from totalcapture.export.skeleton import build_skeleton, posed_world

BLENDER = shutil.which("blender")
PROBE = Path(__file__).with_name("blender_probe.py")
pytestmark = pytest.mark.skipif(BLENDER is None, reason="Debian's blender is not installed (scripts/setup.sh installs it)")


def _probe(fmt: str, path: Path, fps: float, frames: list[int], out: Path) -> dict:
    cmd = [BLENDER, "-b", "--factory-startup", "--python", str(PROBE), "--", fmt, str(path), str(fps), str(out)]
    run = subprocess.run(cmd + [str(f) for f in frames], capture_output=True, text=True, timeout=300)
    assert out.exists(), run.stdout[-3000:] + run.stderr[-3000:]
    return json.loads(out.read_text())


def _ours(frank, run: Path, person: int):
    motion = read_motion(open_run(run), frank, person)
    sk = build_skeleton(frank, motion.identity_params)
    baked = motion.baked(frank)
    return sk, lambda f: dict(zip(sk.names, posed_world(frank, sk, baked[f])[:, :3, 3]))


def test_blender_imports_the_glb(frank, synthetic_run, tmp_path):
    path = export_run(synthetic_run, "glb", tmp_path, people=[0])[0]
    frames = [0, 9, 12, 25, 39]                                   # keyed frames (10 and 11 failed)
    got = _probe("glb", path, 30.0, frames, tmp_path / "glb.json")
    sk, ours = _ours(frank, synthetic_run, 0)
    assert sorted(got["bones"]) == sorted(sk.names)
    assert got["frame_range"] == [0.0, 39.0]
    for f in frames:
        want = ours(f)
        err = max(np.linalg.norm(np.array(got["positions"][str(f)][n]) - want[n]) for n in sk.names)
        assert err < 1e-3, (f, err)


def test_blender_imports_the_bvh(frank, synthetic_run, tmp_path):
    path = export_run(synthetic_run, "bvh", tmp_path, people=[0])[0]
    frames = [0, 11, 25, 39]                                     # BVH frame f is Blender frame f + 1
    got = _probe("bvh", path, 30.0, [f + 1 for f in frames], tmp_path / "bvh.json")
    sk, ours = _ours(frank, synthetic_run, 0)
    assert sorted(got["bones"]) == sorted(sk.names)               # (in the file's depth-first order)
    assert got["frame_range"] == [1.0, 40.0]
    for f in frames:
        want = ours(9 if f == 11 else f)                          # frame 11 failed: it holds frame 9's pose
        err = max(np.linalg.norm(np.array(got["positions"][str(f + 1)][n]) - want[n]) for n in sk.names)
        assert err < 1e-3, (f, err)

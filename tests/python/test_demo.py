"""The demo (README command 1) writes its meshes and pictures, and they hold a posed person; its
studio part writes the silhouette table and overlap picture."""
from __future__ import annotations

import json

import numpy as np


def test_demo_writes_meshes_and_pictures(real_models, tmp_path):
    import trimesh
    from totalcapture.demo import run_demo
    written = run_demo(out_dir=tmp_path, progress=False)
    assert len(written["meshes"]) == 12 and len(written["pictures"]) == 5
    # The studio part: the paper's three rows on a small capture, with the overlap picture.
    table = (tmp_path / "studio" / "silhouettes.md").read_text()
    for row in ("body only", "Frank, keypoints", "Frank, keypoints + ICP"):
        assert row in table
    assert (tmp_path / "studio" / "overlap.png").stat().st_size > 10_000
    summary = json.loads((tmp_path / "demo_summary.json").read_text())
    assert summary == written
    scene = trimesh.load(tmp_path / "person1_wave.glb")
    assert set(scene.geometry) == {"body", "face", "left_hand", "right_hand"}
    mesh = trimesh.load(tmp_path / "person1_wave.obj", process=False)
    height = np.ptp(mesh.vertices[:, 2])
    assert 1.4 < height < 2.4          # a standing adult with a raised arm, in metres
    import matplotlib.image as mpimg
    img = mpimg.imread(tmp_path / "people_front.png")
    assert img.shape[0] > 400 and (img[..., :3] < 0.95).mean() > 0.05   # not a blank picture
    assert not list(tmp_path.glob("*.tmp*"))

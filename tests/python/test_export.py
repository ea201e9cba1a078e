"""`totalcapture export`: GLB re-read and skinned with its own data reproduces Frank, BVH round
trips through bvhio, NPZ re-poses exactly, PLY sequences, gaps, and bad input."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from run_fixtures import SYNTHETIC_FAILED, needs_p2s, pose2sim_run, synthetic_run  # noqa: F401 (fixtures)
from totalcapture.cli import main as cli_main
from totalcapture.export import RunError, export_run, load_motion
from totalcapture.export.axes import points_y_up
from totalcapture.export.glb_skinning import GlbFile, glb_rule_problems
from totalcapture.export.motion import read_motion
from totalcapture.export.run_reader import open_run
from totalcapture.export.skeleton import build_skeleton, posed_world
from totalcapture.export.skin_weights import composed_weights


def _fit_params(frank, run: Path, frame: int, person: int) -> np.ndarray:
    data = json.loads((run / "fits" / f"{frame:06d}_p{person}.json").read_text())
    x = frank.zero_params()
    for b in frank.blocks:
        x[frank.block(b["name"])] = data["parameters"][b["name"]]
    return x


def _glb_vs_frank(frank, run: Path, glb: Path, person: int, keys: int = 5) -> float:
    """Largest vertex distance (m) between the GLB skinned at `keys` keys and Frank's forward of
    the same frame's pose on the identity the GLB bakes."""
    g = GlbFile.read(glb)
    motion = read_motion(open_run(run), frank, person)
    keyed = np.flatnonzero(motion.fitted)
    baked = motion.baked(frank)[keyed]
    worst = 0.0
    for k in np.linspace(0, len(keyed) - 1, keys).round().astype(int):
        ours = points_y_up(frank.forward(baked[k]))
        worst = max(worst, float(np.linalg.norm(g.skinned_vertices(k) - ours, axis=1).max()))
    return worst


def test_composed_weights_are_exact_where_not_flagged(frank, synthetic_run):
    """The unflagged vertices' composed weights skin exactly like Frank (no fit, no correction)."""
    from totalcapture.export.bind_shape import bind_vertices
    from totalcapture.export.skeleton import skinning_transforms
    x = _fit_params(frank, synthetic_run, 30, 0)
    x[frank.block("expression")] = 0.0
    sk = build_skeleton(frank, x)
    w, inexact = composed_weights(frank, sk)
    assert ((w > 0).sum(1)[~inexact] <= 4).all()
    assert np.allclose(w.sum(1), 1.0)
    t = skinning_transforms(frank, sk, x)
    bind = bind_vertices(frank, x)
    m = np.einsum("nj,jab->nab", w, t)
    skinned = np.einsum("nab,nb->na", m[:, :, :3], bind) + m[:, :, 3]
    err = np.linalg.norm(skinned - frank.forward(x), axis=1)
    assert err[~inexact].max() < 1e-9
    assert 0 < inexact.sum() < 0.1 * len(inexact)


def test_glb_reproduces_frank_and_validates(frank, synthetic_run, tmp_path):
    import trimesh.exchange.gltf as trimesh_gltf
    paths = export_run(synthetic_run, "glb", tmp_path)
    assert [p.name for p in paths] == ["p0.glb", "p1.glb"]
    for person, path in enumerate(paths):
        g = GlbFile.read(path)
        trimesh_gltf.validate(json.loads(g.gltf.gltf_to_json()))   # the Khronos glTF 2.0 JSON schema
        assert glb_rule_problems(g) == []
        assert _glb_vs_frank(frank, synthetic_run, path, person) < 1e-3
        prim = g.gltf.meshes[0].primitives[0]
        w = g.accessor(prim.attributes.WEIGHTS_0)
        assert w.shape[1] == 4 and np.allclose(w.sum(1), 1.0, atol=1e-6) and (w >= 0).all()
        assert len(g.gltf.skins[0].joints) == 59
        names = g.gltf.meshes[0].extras["targetNames"]
        assert names[:52] == frank.parts["face"].expression_names
        # Failed frames have no key: the key times skip them, the others are frame / 30 s.
        gaps = {f for f, p in SYNTHETIC_FAILED if p == person}
        frames = [f for f in range(40) if f not in gaps]
        assert np.allclose(g.key_times(), np.array(frames) / 30.0, atol=1e-6)
        extras = g.gltf.asset.extras["totalcapture"]
        assert extras["gaps"] == sorted(gaps) and extras["keyed_frames"] == frames
        assert extras["skinning"]["corrected_max_mm"] < 1.0


def test_glb_without_corrections_reports_its_miss(frank, synthetic_run, tmp_path):
    """The plain 4-influence skin misses by millimetres at the hips; the file says by how much."""
    from totalcapture.export.rig import RigOptions
    path = export_run(synthetic_run, "glb", tmp_path, people=[0], rig_options=RigOptions(corrections=False))[0]
    g = GlbFile.read(path)
    skin = g.gltf.asset.extras["totalcapture"]["skinning"]
    assert skin["corrective_targets"] == 0
    measured = _glb_vs_frank(frank, synthetic_run, path, 0, keys=38)
    assert measured * 1e3 == pytest.approx(skin["skin_max_mm"], rel=0.02, abs=0.01)


def test_bvh_round_trips_through_bvhio(frank, synthetic_run, tmp_path):
    import bvhio
    paths = export_run(synthetic_run, "bvh", tmp_path, people=[0])
    assert [p.name for p in paths] == ["p0.bvh", "p0.bvh.json"]
    side = json.loads(paths[1].read_text())
    assert side["held_frames"] == [10, 11] and side["frames"] == list(range(40))
    root = bvhio.readAsHierarchy(str(paths[0]))
    assert abs(bvhio.readAsBvh(str(paths[0])).FrameTime - 1 / 30) < 1e-9
    joints = {j.Name: j for j, _, _ in root.layout()}
    motion = read_motion(open_run(synthetic_run), frank, 0)
    sk = build_skeleton(frank, motion.identity_params)
    assert set(joints) == set(sk.names)
    baked = motion.baked(frank)
    for f in (0, 9, 10, 11, 25, 39):
        source = 9 if f in (10, 11) else f                     # held: the last fitted pose
        root.loadPose(f)
        ours = points_y_up(posed_world(frank, sk, baked[source])[:, :3, 3])
        theirs = np.array([joints[n].PositionWorld for n in sk.names])
        assert np.linalg.norm(theirs - ours, axis=1).max() < 1e-4


def test_npz_reposes_the_fits_exactly(frank, synthetic_run, tmp_path):
    path = export_run(synthetic_run, "npz", tmp_path, people=[1])[0]
    motion = load_motion(path)
    assert motion.metadata["status"][20] == "failed" and not motion.fitted[20]
    for f in (0, 19, 21, 39):
        x = _fit_params(frank, synthetic_run, f, 1)
        assert np.array_equal(motion.params(f), x)
        assert np.array_equal(motion.mesh(frank, f), frank.forward(x))
    assert motion.arrays["body_pose"].shape == (40, 22, 3)
    assert motion.arrays["keypoints.body25"].shape == (40, 25, 3)
    assert np.isnan(motion.arrays["keypoints.body25"][20]).all()
    with pytest.raises(ValueError, match="not fitted"):
        motion.params(20)


def test_ply_sequence_holds_each_frames_own_fit(frank, synthetic_run, tmp_path):
    from totalcapture.io.point_cloud import read_point_cloud
    folder = export_run(synthetic_run, "ply-sequence", tmp_path, people=[0])[0]
    files = sorted(folder.glob("*.ply"))
    assert len(files) == 38 and not (folder / "000010.ply").exists()
    v = read_point_cloud(folder / "000003.ply").points
    assert np.abs(v - frank.forward(_fit_params(frank, synthetic_run, 3, 0))).max() < 1e-6


def test_cli_export_default_folder(frank, synthetic_run, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(synthetic_run, run)
    assert cli_main(["export", str(run), "--format", "npz", "--quiet"]) == 0
    assert sorted(p.name for p in (run / "export").iterdir()) == ["p0.npz", "p1.npz"]
    assert "p0.npz" in capsys.readouterr().out


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


@pytest.mark.parametrize("damage, message", [
    ("unfinished", "unfinished run"),
    ("empty", "empty run"),
    ("model_key", "another model version"),
    ("block", "another model version"),
    ("bad_json", "not valid JSON"),
    ("no_run_json", "run.json: not found"),
])
def test_bad_runs_are_refused_by_name_and_leave_nothing(frank, synthetic_run, tmp_path, damage, message, capsys):
    run = _copy(synthetic_run, tmp_path / "run")
    if damage == "unfinished":
        (run / "summary.json").unlink()
    elif damage == "empty":
        shutil.rmtree(run / "fits")
    elif damage == "model_key":
        data = json.loads((run / "run.json").read_text())
        data["model_key"] = "0123456789abcdef"
        (run / "run.json").write_text(json.dumps(data))
    elif damage == "block":
        fit = run / "fits" / "000007_p1.json"
        data = json.loads(fit.read_text())
        data["parameters"]["body_identity"] = data["parameters"]["body_identity"][:10]
        fit.write_text(json.dumps(data))
    elif damage == "bad_json":
        (run / "fits" / "000007_p1.json").write_text("{not json")
    elif damage == "no_run_json":
        (run / "run.json").unlink()
    with pytest.raises(ValueError, match=message):
        export_run(run, "glb")
    assert not (run / "export").exists() or not any((run / "export").iterdir())
    assert cli_main(["export", str(run), "--format", "bvh", "--quiet"]) == 1
    err = capsys.readouterr().err
    assert message in err and str(run) in err
    assert not (run / "export").exists() or not any((run / "export").iterdir())


def test_unknown_format_is_refused(synthetic_run, capsys):
    with pytest.raises(ValueError, match="format: 'fbx' is not one of glb, bvh, npz, ply-sequence"):
        export_run(synthetic_run, "fbx")
    with pytest.raises(SystemExit):
        cli_main(["export", str(synthetic_run), "--format", "fbx"])
    assert "invalid choice: 'fbx'" in capsys.readouterr().err


def test_run_without_a_frame_rate_needs_one(frank, synthetic_run, tmp_path):
    run = _copy(synthetic_run, tmp_path / "run")
    data = json.loads((run / "run.json").read_text())
    data.pop("frame_rate")
    (run / "run.json").write_text(json.dumps(data))
    with pytest.raises(RunError, match="frame_rate"):
        export_run(run, "bvh")
    path = export_run(run, "bvh", fps=24.0, people=[0])[1]
    assert json.loads(path.read_text())["frame_rate"] == 24.0


@needs_p2s
def test_real_capture_exports(frank, pose2sim_run, tmp_path):
    """A real fit (Pose2Sim, 12 frames, two people): GLB to 1 mm of Frank, frame rate from the videos."""
    paths = export_run(pose2sim_run, "glb", tmp_path)
    assert [p.name for p in paths] == ["p0.glb", "p1.glb"]
    assert _glb_vs_frank(frank, pose2sim_run, paths[0], 0) < 1e-3
    g = GlbFile.read(paths[0])
    assert g.gltf.asset.extras["totalcapture"]["frame_rate"] == pytest.approx(60.0)
    assert np.allclose(np.diff(g.key_times()), 1 / 60, atol=1e-6)


def test_a_track_run_exports_from_its_fit_files(frank, synthetic_run, tmp_path):
    """A run finished by track.json, with no frame summaries: a missing fit file is a gap (absent)."""
    run = _copy(synthetic_run, tmp_path / "run")
    (run / "summary.json").rename(run / "track.json")
    shutil.rmtree(run / "frames")
    data = json.loads((run / "run.json").read_text())
    data["format"] = "totalcapture-track-run"
    (run / "run.json").write_text(json.dumps(data))
    motion = load_motion(export_run(run, "npz", people=[0])[0])
    assert motion.metadata["status"][10] == "absent" and motion.metadata["run_format"] == "totalcapture-track-run"
    side = json.loads(export_run(run, "bvh", people=[0])[1].read_text())
    assert side["held_frames"] == [10, 11]

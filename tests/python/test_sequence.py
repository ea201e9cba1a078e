"""Rendered sequences (ground truth for tracking): smooth motion within the joint limits, the
written capture read back by the project's readers and fitted, detections within their noise,
textures that optical flow follows, determinism and resuming."""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from totalcapture.io.calibration import read_calibration
from totalcapture.io.detections_openpose import read_openpose_sequence
from totalcapture.io.sequence_file import read_sequence
from totalcapture.studio import sequence as sequence_module
from totalcapture.studio.render import CameraRays
from totalcapture.studio.rig import RingOptions, ring_rig
from totalcapture.studio.sequence import SequenceOptions, render_sequence
from totalcapture.studio.textured_render import CompositeView, composite
from totalcapture.synthetic.motion import MotionOptions, limit_excess, make_motion

FRAMES, CAMERAS, SEED, SIZE = 5, 3, 1, (640, 480)   # seed 1: the first frames move briskly


@pytest.fixture(scope="module")
def sequence(frank, ctx, tmp_path_factory):
    """A 5-frame, 3-camera sequence rendered through the command line."""
    from totalcapture.cli import main
    out = tmp_path_factory.mktemp("seq") / "seq"
    rc = main(["studio", "sequence", "--out", str(out), "--frames", str(FRAMES), "--cameras", str(CAMERAS),
               "--seed", str(SEED), "--size", f"{SIZE[0]}x{SIZE[1]}", "--quiet",
               "--model", str(frank.metadata["path"])])
    assert rc == 0
    return out


# ---- motion -------------------------------------------------------------------------------

def test_motion_is_deterministic_and_does_not_depend_on_its_length(frank):
    a = make_motion(frank, 40, seed=3)
    b = make_motion(frank, 40, seed=3)
    assert a.params.tobytes() == b.params.tobytes()
    longer = make_motion(frank, 70, seed=3)
    assert longer.params[:40].tobytes() == a.params.tobytes()
    other = make_motion(frank, 40, seed=4)
    assert np.abs(other.params - a.params).max() > 0.1


def test_motion_holds_the_joint_limits_at_every_frame(frank):
    # Wide keys (half the range as sd) put many of them on the limits: a spline that overshoots
    # its keys (Catmull-Rom, interpolating cubics) would leave the box between them.
    m = make_motion(frank, 150, seed=1, options=MotionOptions(pose_spread=0.5, face_spread=0.6,
                                                              key_interval_s=(0.3, 0.5)))
    worst = {k: max(limit_excess(frank, x)[k] for x in m.params) for k in limit_excess(frank, m.params[0])}
    assert all(v <= 1e-12 for v in worst.values()), worst
    # The motion uses the range: joints move by tens of degrees, fingers curl, expressions change.
    body = m.params[:, frank.block("body_pose")][:, 3:]
    assert np.degrees(body.max(axis=0) - body.min(axis=0)).max() > 60
    assert np.ptp(m.params[:, frank.block("left_hand_pose")], axis=0).max() > 0.8
    assert np.ptp(m.params[:, frank.block("expression")], axis=0).max() > 0.3


def test_motion_is_smooth_upright_and_on_the_floor(frank):
    m = make_motion(frank, 90, seed=2)
    verts = np.stack([frank.forward(x) for x in m.params])
    speed = np.linalg.norm(np.diff(verts, axis=0), axis=2) * 1e3            # mm per frame
    acc = np.linalg.norm(verts[2:] - 2 * verts[1:-1] + verts[:-2], axis=2) * 1e3
    jerk = np.linalg.norm(np.diff(verts, n=3, axis=0), axis=2) * 1e3
    assert np.median(speed) > 2.0                      # it moves...
    assert speed.max() < 100.0                          # ...at human speeds (< 3 m/s at 30 fps),
    assert acc.max() < 15.0 and jerk.max() < 3.0        # with no jumps or kinks
    pose = m.params[:, frank.block("body_pose")]
    assert np.abs(np.diff(pose, axis=0)).max() < 0.1    # no angle-axis wrap (rad per frame)
    body = frank.parts["body"]
    names = body.joint_names
    for x in m.params[::10]:
        s = frank.split(x)["body"]
        j = body.joint_positions(s["pose"], s["identity"], s["translation"])
        up = j[names.index("neck_01")] - 0.5 * (j[names.index("foot_l")] + j[names.index("foot_r")])
        assert np.degrees(np.arccos(up[2] / np.linalg.norm(up))) < 0.5
    lowest = verts[:, :, 2].min(axis=1)
    assert np.abs(lowest).max() < 0.02                 # feet on the floor within the smoothing


# ---- occlusion ------------------------------------------------------------------------------

def test_a_body_joint_is_hidden_by_other_parts_and_the_room_not_by_its_own_limb(frank):
    import trimesh
    from totalcapture.studio.render import RayCaster
    from totalcapture.studio.rig import intrinsics, look_at
    from totalcapture.studio.scene import Label, SceneMesh
    from totalcapture.studio.sequence_detections import DetectionOptions, Occluders, occlusion_rule, unoccluded
    body = frank.parts["body"]
    names = body.joint_names
    rule = occlusion_rule("body25", names, body.parents, DetectionOptions())
    elbow = 6                                           # body25 left_elbow: joint lowerarm_l
    cam = look_at("c", (0.0, -3.0, 1.0), (0.0, 0.0, 1.0), intrinsics((64, 48), 50.0), (64, 48))
    joint = np.array([[0.0, 0.0, 1.0]])

    def ball(centre, radius):
        b = trimesh.creation.icosphere(subdivisions=3, radius=radius)
        return np.asarray(b.vertices) + centre, np.asarray(b.faces)

    def seen(parts, room=()):
        verts, faces, joints, off = [], [], [], 0
        for centre, radius, j in parts:
            v, f = ball(np.asarray(centre, float), radius)
            verts.append(v)
            faces.append(f + off)
            joints.append(np.full(len(f), names.index(j)))
            off += len(v)
        person = RayCaster([SceneMesh("p", np.concatenate(verts), np.concatenate(faces), Label.SKIN, (1, 1, 1))])
        walls = RayCaster([SceneMesh("r", *ball(np.asarray(c, float), r), Label.CLUTTER, (1, 1, 1)) for c, r in room]) \
            if room else None
        points = np.repeat(joint, 25, axis=0)           # only row `elbow` matters here
        return unoccluded(Occluders(person, np.concatenate(joints), walls), cam, points, rule)[elbow]

    arm = ((0.0, 0.0, 1.0), 0.05, "lowerarm_l")          # the joint inside its own limb: 5 cm of skin
    assert seen([arm])
    assert seen([arm, ((0.0, -0.12, 1.0), 0.04, "upperarm_l")])     # its upper arm in front: near
    assert not seen([arm, ((0.0, -0.25, 1.0), 0.08, "spine_03")])   # the trunk in front (3 bones)
    assert not seen([arm, ((0.0, -0.25, 1.0), 0.05, "lowerarm_r")]) # the other arm in front
    assert not seen([arm], room=[((0.0, -1.0, 1.0), 0.1)])          # a box in front
    assert seen([arm], room=[((0.0, 1.0, 1.0), 0.1)])               # a box behind
    # A surface keypoint (the nose) has only its small tolerance: 5 cm of skin in front hides it.
    head = ball(np.array([0.0, 0.0, 1.0]), 0.05)
    occluders = Occluders(RayCaster([SceneMesh("p", *head, Label.SKIN, (1, 1, 1))]),
                          np.full(len(head[1]), names.index("head")))
    assert not unoccluded(occluders, cam, np.repeat(joint, 25, axis=0), rule)[0]


# ---- the written capture ------------------------------------------------------------------

def test_the_capture_reads_back_with_the_project_readers(sequence, frank):
    from totalcapture.tracking.frame_sources import find_frame_sources
    truth = read_sequence(sequence)
    names = truth.cameras
    assert names == [f"cam{i:02d}" for i in range(1, CAMERAS + 1)]
    cams = read_calibration(sequence / "calibration.json")
    rig = ring_rig(RingOptions(n=CAMERAS, size=SIZE, seed=SEED))
    for a, b in zip(cams, rig):
        assert a.name == b.name and a.size == b.size
        for f in ("K", "dist", "R", "t"):
            np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    det = read_openpose_sequence(sequence / "pose", layout="BODY_25", cameras=names)
    assert det.cameras == names and det.frame_ids() == list(range(FRAMES))
    videos = find_frame_sources(sequence / "videos", names)
    assert sorted(videos) == names
    for path in videos.values():
        cap = cv2.VideoCapture(str(path))
        assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == FRAMES
        ok, image = cap.read()
        assert ok and image.shape == (SIZE[1], SIZE[0], 3)
        cap.release()
    assert not (sequence / "images").exists() and not (sequence / ".partial").exists()
    # The truth recomputes: the stored keypoints are those of the skin made from the parameters.
    from totalcapture.model.keypoint_regressors import keypoint_regressors, regress
    regs = keypoint_regressors(frank)
    for i in (0, FRAMES - 1):
        skin = truth.skin(frank, i)
        for conv, k in truth.keypoints.items():
            np.testing.assert_allclose(regress(regs[conv], skin), k[i], atol=1e-9)
    gap = np.linalg.norm(truth.skin(frank, 0) - truth.model_vertices(frank, 0), axis=1)
    assert 0.005 < np.sqrt((gap ** 2).mean()) < 0.05          # a shape outside the model's bases


def test_detections_reproject_the_true_keypoints_within_their_noise(sequence):
    truth = read_sequence(sequence)
    cams = read_calibration(sequence / "calibration.json")
    det = read_openpose_sequence(sequence / "pose", layout="BODY_25", cameras=truth.cameras)
    seen_err, guessed_err, inside, written = [], [], 0, 0
    for i, f in enumerate(truth.frames):
        for c, cam in enumerate(cams):
            people = det.frames[int(f)][cam.name]
            assert len(people) == 1 and people[0].id is None
            for conv, X in truth.keypoints.items():
                uv = cam.project(X[i])
                got = people[0].keypoints.get(conv, np.full((len(uv), 3), np.nan))
                d = truth.detected[conv][i, c]
                np.testing.assert_array_equal(np.isfinite(got[:, 0]), d)
                assert ((got[d, 2] > 0) & (got[d, 2] < 1)).all()
                v = truth.visible[conv][i, c]
                seen_err.append((got[:, :2] - uv)[d & v])
                guessed_err.append((got[:, :2] - uv)[d & ~v])
                w, h = cam.size
                inside += int((np.isfinite(uv).all(axis=1) & (uv[:, 0] >= 0) & (uv[:, 0] <= w - 1)
                               & (uv[:, 1] >= 0) & (uv[:, 1] <= h - 1)).sum())
                written += int(d.sum())
    seen, guessed = np.concatenate(seen_err), np.concatenate(guessed_err)
    assert len(seen) > 800 and len(guessed) > 100
    assert 2.7 < seen.std(axis=0).min() <= seen.std(axis=0).max() < 3.3       # 3 px
    assert np.abs(seen.mean(axis=0)).max() < 0.3
    assert 5.0 < guessed.std() < 7.0                                         # occluded: 2 x 3 px
    assert 0.84 < written / inside < 0.94                                    # 10 % missing at random


def test_fit_runs_on_the_sequence_with_a_sensible_reprojection(sequence, frank, tmp_path):
    from totalcapture.pipeline.fit_capture import CaptureFitOptions, params_from_fit, read_fit
    from totalcapture.pipeline.run_capture import run_capture
    out = tmp_path / "fit"
    s = run_capture(frank, out, calibration=str(sequence / "calibration.json"), detections=str(sequence / "pose"),
                    layout="body25", videos=str(sequence / "videos"), overlays=1,
                    options=CaptureFitOptions(write_meshes=False, progress=False))
    assert s["fits"] == FRAMES and s["failed"] == 0
    assert s["reprojection_median_px"] < 7.0            # 3 px noise, occluded points guessed at 6 px
    truth = read_sequence(sequence)
    errors = []
    for i, f in enumerate(truth.frames):
        x = params_from_fit(frank, read_fit(out / "fits" / f"{int(f):06d}_p0.json"))
        errors.append(np.linalg.norm(frank.forward(x) - truth.skin(frank, i), axis=1).mean())
    assert np.mean(errors) < 0.035                      # metres: the fit lies on the person
    assert len(s["overlays"]) == CAMERAS


# ---- the texture: does optical flow follow the surface? ------------------------------------

def test_optical_flow_follows_the_textured_surface(sequence, frank, ctx):
    from totalcapture.evaluation.sequence_flow import flow_errors, sequence_flow_check, sequence_person
    from totalcapture.studio.sequence_scene import PersonLook
    # DIS on the videos (what a tracker reads) against the true motion of the vertices seen.
    r = sequence_flow_check(sequence, frank, ctx, pairs=[(0, 1), (1, 2), (2, 3)], methods=("dis", "lk"))
    print(f"flow vs truth on the videos, {r['points']} vertex motions: true motion median "
          f"{r['true_motion_median_px']:.2f} px; DIS median {r['dis']['median_px']:.2f} px, p90 "
          f"{r['dis']['p90_px']:.2f} px; LK median {r['lk']['median_px']:.2f} px, p90 {r['lk']['p90_px']:.2f} px")
    assert r["points"] > 10000 and r["true_motion_median_px"] > 1.0        # the person moves
    assert r["dis"]["median_px"] < 0.6 and r["dis"]["p90_px"] < 2.0
    assert r["dis"]["median_px"] < 0.4 * r["true_motion_median_px"]        # far better than no motion
    assert r["lk"]["median_px"] < 0.6 and r["lk"]["lost"] < 0.02 * r["points"]
    # It is the pattern that flow follows: clean renders over two frames, with and without it.
    truth = read_sequence(sequence)
    cams = read_calibration(sequence / "calibration.json")
    person = sequence_person(frank, ctx, truth.manifest)
    look, flat = PersonLook(person, SEED), PersonLook(person, SEED)
    flat.patterns = [replace(p, contrast=0.0) for p in flat.patterns]
    v0, v2 = (person.surfaces(truth.params[i])[2] for i in (1, 3))
    medians = {}
    for name, lk in (("textured", look), ("flat", flat)):
        errors = []
        for cam in cams:
            w, h = cam.size
            rays = CameraRays.of(cam)
            empty = CompositeView(np.full((h, w, 3), 60.0), np.full((h, w), np.inf), np.full((h, w), -1, np.int32),
                                  np.zeros((h, w), np.int32))
            views = [composite(empty, lk.scene(v), cam, rays, v) for v in (v0, v2)]
            grey = [cv2.cvtColor(np.clip(v.rgb + 0.5, 0, 255).astype(np.uint8), cv2.COLOR_RGB2GRAY) for v in views]
            errors.append(flow_errors(cam, views[0], v0, v2, *grey)[0])
        medians[name] = float(np.median(np.concatenate(errors)))
    print(f"over two frames, DIS median: textured {medians['textured']:.2f} px, flat {medians['flat']:.2f} px")
    assert medians["textured"] < 0.85 * medians["flat"]


# ---- determinism and resuming -------------------------------------------------------------

def _digests(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_an_interrupted_render_resumes_to_the_same_bytes(sequence, frank, ctx, tmp_path, monkeypatch):
    out = tmp_path / "again"
    real = sequence_module.render_frame
    calls = []

    def crash_on_the_third_frame(*args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt       # as a user's Ctrl-C (or a kill) would stop it
        return real(*args, **kwargs)
    monkeypatch.setattr(sequence_module, "render_frame", crash_on_the_third_frame)
    with pytest.raises(KeyboardInterrupt):
        render_sequence(frank, out, frames=FRAMES, cameras=CAMERAS, seed=SEED, size=SIZE, ctx=ctx)
    monkeypatch.setattr(sequence_module, "render_frame", real)
    assert not (out / "sequence.json").exists()
    assert len(list((out / ".partial").glob("truth_*.npz"))) == 2
    # A temporary file as a kill during a write leaves it; the resumed render must remove it.
    (out / "pose" / "cam01_json" / "cam01_000000000002_keypoints.json.x1y2.tmp.json").write_text("{")
    r = render_sequence(frank, out, frames=FRAMES, cameras=CAMERAS, seed=SEED, size=SIZE, ctx=ctx)
    assert r.frames_rendered == FRAMES - 2
    assert _digests(out) == _digests(sequence)        # the command line's render, byte for byte
    again = render_sequence(frank, out, frames=FRAMES, cameras=CAMERAS, seed=SEED, size=SIZE, ctx=ctx)
    assert again.frames_rendered == 0                  # finished: left as it is
    with pytest.raises(ValueError, match="another sequence"):
        render_sequence(frank, out, frames=FRAMES, cameras=CAMERAS, seed=SEED + 1, size=SIZE, ctx=ctx)


# ---- bad input ----------------------------------------------------------------------------

def test_bad_arguments_and_files_are_named(tmp_path, frank):
    from totalcapture.cli import main
    assert main(["studio", "sequence", "--out", str(tmp_path / "x"), "--frames", "0"]) == 1
    with pytest.raises(SystemExit):
        main(["studio", "sequence", "--out", str(tmp_path / "x"), "--size", "640by480"])
    with pytest.raises(ValueError, match="supersample"):
        SequenceOptions(supersample=0)
    with pytest.raises(ValueError, match="body25b"):
        SequenceOptions(body_layout="BODY_25B")          # its body convention is not detected
    with pytest.raises(ValueError, match="sequence.json"):
        read_sequence(tmp_path)
    with pytest.raises(ValueError, match="heading_deg"):
        MotionOptions(heading_deg=(-200.0, 0.0))
    with pytest.raises(ValueError, match="identity"):
        make_motion(frank, 3, 0, identity=np.zeros(3))

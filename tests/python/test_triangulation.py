"""Robust multi-view triangulation (totalcapture.triangulation) on synthetic rigs with ground truth,
and on the two real captures in ../shared/data/real when that folder is there."""
from __future__ import annotations

import glob
import os

import numpy as np
import pytest

from totalcapture.cameras import DetectionSequence, Person2D
from totalcapture.keypoints import load_convention
from totalcapture.synthetic.camera_rig import blob_person, camera_ring, detect, rotate_camera
from totalcapture.triangulation import (Observations, TriangulationOptions, ViewGeometry, check_cameras,
                                        triangulate_points, triangulate_sequence)
from totalcapture.triangulation.dlt import triangulate_dlt
from totalcapture.triangulation.views import distortion_jacobian

BODY_HANDS = ["body25b", "hand21_left", "hand21_right"]
REAL = os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "data", "real")


def people_sequence(frames, conventions=BODY_HANDS, seed=0, centres=((0.0, 0.0, 1.0),)):
    rng = np.random.default_rng(seed)
    return {f: [blob_person(conventions, rng, centre=c) for c in centres] for f in range(frames)}


def errors_mm(result, gt, person_of=None):
    """conv -> all 3D errors (mm) of the triangulated person matched to each ground-truth person."""
    out = {}
    for f, people in gt.items():
        for i, truth in enumerate(people):
            p = result.frames[f][0] if person_of is None else result.person(f, person_of[i])
            for conv, X in truth.items():
                out.setdefault(conv, []).append(1000 * np.linalg.norm(p.keypoints[conv][:, :3] - X, axis=1))
    return {c: np.concatenate(v) for c, v in out.items()}


def all_errors(result, gt):
    return np.concatenate(list(errors_mm(result, gt).values()))


def observations(cams, X, noise_px=0.0, seed=0):
    rng = np.random.default_rng(seed)
    raw = np.stack([c.project(X) for c in cams], axis=1)
    raw = raw + rng.normal(scale=noise_px, size=raw.shape) if noise_px else raw
    uv = np.stack([c.undistort(raw[:, v]) for v, c in enumerate(cams)], axis=1)
    jac = np.stack([distortion_jacobian(c, uv[:, v]) for v, c in enumerate(cams)], axis=1)
    return Observations(uv, raw, np.full(raw.shape[:2], 0.9), jac), raw


@pytest.fixture(scope="module")
def rig6():
    return camera_ring(6, jitter=0.1, seed=1)


def random_points(n, seed=0):
    return np.random.default_rng(seed).uniform([-0.6, -0.6, 0.1], [0.6, 0.6, 1.9], size=(n, 3))


# --- per-point building blocks -------------------------------------------------------------

def test_dlt_is_exact_on_undistorted_points(rig6):
    X = random_points(500)
    obs, _ = observations(rig6, X)
    geom = ViewGeometry(rig6)
    Xd = triangulate_dlt(geom.Rt, geom.normalised(obs.uv), obs.conf)
    assert np.abs(Xd - X).max() < 1e-9
    # Two views suffice, one does not.
    w = np.zeros_like(obs.conf)
    w[:, [1, 4]] = 1.0
    assert np.abs(triangulate_dlt(geom.Rt, geom.normalised(obs.uv), w) - X).max() < 1e-9
    w[:, 4] = 0.0
    assert np.isnan(triangulate_dlt(geom.Rt, geom.normalised(obs.uv), w)).all()


def test_distortion_jacobian_matches_opencv(rig6):
    cam = rig6[0]
    uv = np.random.default_rng(3).uniform([0, 0], cam.size, size=(300, 2))
    J = distortion_jacobian(cam, uv)
    # Numerical derivative of "ideal pixel -> image pixel" through cv2 (via normalised points).
    import cv2
    h = 1e-3
    Kinv = np.linalg.inv(cam.K)

    def f(u):
        xn = np.c_[u, np.ones(len(u))] @ Kinv.T
        p, _ = cv2.projectPoints(xn, np.zeros(3), np.zeros(3), cam.K, cam.dist)
        return p.reshape(-1, 2)

    Jn = np.stack([(f(uv + [h, 0]) - f(uv - [h, 0])) / (2 * h), (f(uv + [0, h]) - f(uv - [0, h])) / (2 * h)], 2)
    assert np.abs(J - Jn).max() < 1e-6
    assert np.abs(J - np.eye(2)).max() > 0.01           # the lens really distorts


def test_refinement_beats_dlt_with_pixel_noise(rig6):
    X = random_points(3000, seed=2)
    obs, _ = observations(rig6, X, noise_px=1.0, seed=2)
    geom = ViewGeometry(rig6)
    lin = triangulate_points(geom, obs, TriangulationOptions(refine_iterations=0))
    ref = triangulate_points(geom, obs, TriangulationOptions())
    e_lin = 1000 * np.linalg.norm(lin.X - X, axis=1)
    e_ref = 1000 * np.linalg.norm(ref.X - X, axis=1)
    assert ref.used.all() and np.isfinite(e_ref).all()
    assert e_ref.mean() < 2.5          # 1 px ~ 2.5 mm per view at 3.5 m; 6 views: ~1.25 mm per axis
    assert e_ref.mean() < e_lin.mean()                  # the LM step is on the right cost
    # Reported per-view errors are image pixels of 1 px Gaussian noise: mean ~ 1.25 * (5/6)^0.5.
    assert 0.9 < np.nanmean(ref.errors_px) < 1.3


def test_ransac_rejects_wrong_detections(rig6):
    X = random_points(4000, seed=4)
    obs, raw = observations(rig6, X, noise_px=2.0, seed=4)
    rng = np.random.default_rng(4)
    bad = rng.random(raw.shape[:2]) < 0.2
    d = rng.normal(size=raw.shape)
    d *= rng.uniform(60, 300, size=raw.shape[:2] + (1,)) / np.linalg.norm(d, axis=2, keepdims=True)
    raw = np.where(bad[..., None], raw + d, raw)
    uv = np.stack([c.undistort(raw[:, v]) for v, c in enumerate(rig6)], axis=1)
    jac = np.stack([distortion_jacobian(c, uv[:, v]) for v, c in enumerate(rig6)], axis=1)
    obs = Observations(uv, raw, obs.conf, jac)
    geom = ViewGeometry(rig6)
    est = triangulate_points(geom, obs, TriangulationOptions())
    good = (~bad).sum(axis=1) >= 3                      # a majority of good views left
    assert (est.used & bad).sum() / bad.sum() < 0.02
    assert (est.used & ~bad).sum() / (~bad).sum() > 0.97
    err = 1000 * np.linalg.norm(est.X - X, axis=1)
    assert np.nanmedian(err[good]) < 6.0 and np.nanpercentile(err[good], 99) < 20.0    # 2 px noise
    naive = 1000 * np.linalg.norm(triangulate_dlt(geom.Rt, geom.normalised(uv), obs.conf) - X, axis=1)
    assert np.nanmedian(naive[good & bad.any(axis=1)]) > 20.0     # without RANSAC it would not hold


# --- whole sequences -----------------------------------------------------------------------

def test_noiseless_model_keypoints_are_recovered_exactly(frank):
    from totalcapture.synthetic.frames import make_frame
    convs = ["body25b", "hand21_left", "hand21_right", "face70"]
    gt = {}
    for f in range(10):
        fr = make_frame(frank, f, convs, sigma_m={})
        c = fr.clean["body25b"].mean(axis=0)
        gt[f] = [{k: v - c + np.array([0.0, 0.0, 1.0]) for k, v in fr.clean.items()}]
    cams = camera_ring(4, jitter=0.1)
    r = triangulate_sequence(cams, detect(cams, gt, keep_outside=True))
    e = all_errors(r, gt)
    assert np.isfinite(e).all() and e.max() < 1e-5
    p = r.frames[3][0]
    assert set(p.keypoints) == set(convs) and p.keypoints["face70"].shape == (70, 4)
    assert p.views_used["body25b"].all() and np.nanmax(p.reprojection_px["hand21_left"]) < 1e-5
    # Confidence: detector 0.9 x 4 views (0.875) x no reprojection error (1).
    assert np.allclose(p.keypoints["body25b"][:, 3], 0.9 * 0.875)
    assert max(r.camera_median_px.values()) < 1e-5 and not r.excluded_cameras


def test_pixel_noise_sequence_accuracy():
    cams = camera_ring(4, jitter=0.1)
    gt = people_sequence(30)
    r = triangulate_sequence(cams, detect(cams, gt, noise_px=1.0, seed=1))
    e = all_errors(r, gt)
    assert np.isnan(e).mean() < 0.01
    assert np.nanmean(e) < 3.0                          # 1 px at 3.5 m with 4 views: ~2 mm
    assert all(0.5 < m < 1.3 for m in r.camera_median_px.values())
    assert r.camera_check is not None and not r.camera_check.excluded


def test_swapped_hands_are_fixed():
    cams = camera_ring(4, jitter=0.1)
    gt = people_sequence(20, seed=2)
    det = detect(cams, gt, noise_px=1.0, seed=2)
    for f in det.frames:                                # half the views call the hands wrongly
        for cam in ("cam0", "cam1"):
            k = det.frames[f][cam][0].keypoints
            k["hand21_left"], k["hand21_right"] = k["hand21_right"], k["hand21_left"]
    r = triangulate_sequence(cams, det)
    e = errors_mm(r, gt)
    assert np.nanmax(np.concatenate([e["hand21_left"], e["hand21_right"]])) < 10.0
    assert sorted(r.frames[5][0].fixes) == ["cam0: hands swapped", "cam1: hands swapped"]
    off = triangulate_sequence(cams, det, TriangulationOptions(fix_hand_sides=False))
    e_off = errors_mm(off, gt)
    assert np.nanmean(np.concatenate([e_off["hand21_left"], e_off["hand21_right"]])) > 50.0


def test_flipped_body_in_one_view_is_fixed():
    mirror = [k.get("mirror", k["index"]) for k in load_convention("body25b")["keypoints"]]
    legs = [k["index"] for k in load_convention("body25b")["keypoints"]
            if any(w in k["name"] for w in ("knee", "ankle", "toe", "heel"))]
    cams = camera_ring(4, jitter=0.1)
    gt = people_sequence(20, conventions=["body25b"], seed=3)
    det = detect(cams, gt, noise_px=1.0, seed=3)
    for f in det.frames:
        p = det.frames[f]["cam1"][0]
        p.keypoints["body25b"] = p.keypoints["body25b"][mirror]           # the whole body flipped
        q = det.frames[f]["cam3"][0].keypoints["body25b"]
        q[legs] = q[[mirror[i] for i in legs]]                             # only the legs swapped
    r = triangulate_sequence(cams, det)
    e = errors_mm(r, gt)["body25b"]
    assert np.nanmax(e) < 10.0
    fixes = r.frames[0][0].fixes
    assert any(s.startswith("cam1: 11 ") for s in fixes) and any(s.startswith("cam3: ") for s in fixes)
    off = triangulate_sequence(cams, det, TriangulationOptions(fix_body_sides=False, check_cameras=False))
    assert np.nanmean(errors_mm(off, gt)["body25b"]) > 30.0


def test_two_people_are_associated_and_keep_their_ids():
    cams = camera_ring(5, jitter=0.1)
    gt = people_sequence(15, seed=4, centres=((-0.2, -0.3, 1.0), (0.5, 0.4, 1.0)))
    det = detect(cams, gt, noise_px=1.0, seed=4)
    rng = np.random.default_rng(4)
    order = {}
    for f, views in det.frames.items():
        for cam, people in views.items():
            o = rng.permutation(len(people))
            views[cam] = [people[i] for i in o]
            order[(f, cam)] = list(o)                 # position in the view -> ground-truth person
    r = triangulate_sequence(cams, det)
    assert all(len(r.frames[f]) == 2 for f in gt)
    ids = []
    for f in gt:
        for p in r.frames[f]:
            truth = {order[(f, cam)][i] for cam, i in p.sources.items()}
            assert len(truth) == 1 and len(p.sources) == 5           # all views, one person
            ids.append((truth.pop(), p.id))
    assert len(set(ids)) == 2                          # the same id for the same person all along
    person_of = dict(ids)
    e = np.concatenate(list(errors_mm(r, gt, person_of).values()))
    assert np.nanmean(e) < 3.0 and np.isnan(e).mean() < 0.01


def test_source_ids_are_used_when_given():
    cams = camera_ring(4, jitter=0.1)
    gt = people_sequence(5, seed=5, centres=((-0.3, 0.0, 1.0), (0.4, 0.3, 1.0)))
    det = detect(cams, gt, noise_px=1.0, seed=5, ids=[7, 3])
    r = triangulate_sequence(cams, det, TriangulationOptions(use_source_ids=True))    # off by default
    assert all(sorted(p.id for p in r.frames[f]) == [3, 7] for f in gt)
    e = np.concatenate(list(errors_mm(r, gt, {0: 7, 1: 3}).values()))
    assert np.nanmean(e) < 3.0


def test_rotated_camera_is_flagged_and_excluded():
    cams = camera_ring(5, jitter=0.1)
    gt = people_sequence(30, seed=6)
    det = detect(cams, gt, noise_px=1.0, seed=6)
    good = triangulate_sequence(cams, det)
    assert not good.excluded_cameras and not check_cameras(cams, det).excluded
    bad = list(cams)
    bad[2] = rotate_camera(cams[2], 5.0)
    chk = check_cameras(bad, det)
    assert chk.excluded_names == ["cam2"] and "px" in chk.excluded[0][1]
    assert chk.median_px["cam2"] > 50 and max(v for k, v in chk.median_px.items() if k != "cam2") < 3
    r = triangulate_sequence(bad, det)
    assert r.excluded_cameras == ["cam2"]
    assert not any(p.views_used[c][:, 2].any() for ps in r.frames.values() for p in ps for c in p.views_used)
    e_bad, e_good = np.nanmean(all_errors(r, gt)), np.nanmean(all_errors(good, gt))
    assert e_bad < 1.3 * e_good + 0.2                 # four cameras instead of five, nothing spoiled
    assert r.camera_median_px["cam2"] != r.camera_median_px["cam2"]         # NaN: never used
    assert all(m < 1.3 for n, m in r.camera_median_px.items() if n != "cam2")


def test_frames_missing_in_one_camera():
    cams = camera_ring(4, jitter=0.1)
    gt = people_sequence(20, seed=7)
    det = detect(cams, gt, noise_px=1.0, seed=7)
    gone = [f for f in det.frames if f % 2]
    for f in gone:
        del det.frames[f]["cam1"]
    det.frames[4]["cam3"] = []                         # a camera that saw nobody
    r = triangulate_sequence(cams, det)
    assert all(len(r.frames[f]) == 1 for f in gt)
    for f in gone:
        p = r.frames[f][0]
        assert "cam1" not in p.sources and not p.views_used["body25b"][:, 1].any()
        assert np.isnan(p.reprojection_px["body25b"][:, 1]).all()
    e = all_errors(r, gt)
    assert np.isnan(e).mean() < 0.01 and np.nanmean(e) < 3.5


def test_points_seen_by_fewer_than_two_views_are_missing():
    cams = camera_ring(4, jitter=0.1)
    gt = people_sequence(3, conventions=["body25b"], seed=8)
    det = detect(cams, gt, noise_px=0.5, seed=8)
    for cam in ("cam1", "cam2", "cam3"):
        det.frames[0][cam][0].keypoints["body25b"][5] = np.nan        # only cam0 sees point 5
    det.frames[1]["cam1"][0].keypoints["body25b"][:, 2] = 0.05        # below min_confidence
    for cam in ("cam2", "cam3"):
        det.frames[1][cam][0].keypoints["body25b"][:, :2] = np.nan
    det.frames[2] = {"cam0": det.frames[2]["cam0"]}                  # one camera only
    r = triangulate_sequence(cams, det)
    k0 = r.frames[0][0].keypoints["body25b"]
    assert np.isnan(k0[5]).all() and np.isfinite(np.delete(k0, 5, axis=0)).all()
    assert r.frames[1] == []                           # cam0 alone is left: nobody to triangulate
    assert r.frames[2] == []


def test_confidence_reflects_views_and_errors():
    cams = camera_ring(4, jitter=0.1)
    gt = people_sequence(2, conventions=["body25b"], seed=9)
    det = detect(cams, gt, noise_px=0.5, seed=9)
    for cam in ("cam2", "cam3"):
        det.frames[0][cam][0].keypoints["body25b"][:10] = np.nan       # points 0-9: 2 views
    c = triangulate_sequence(cams, det).frames[0][0].keypoints["body25b"][:, 3]
    assert np.all((c > 0) & (c <= 1))
    assert c[:10].max() < c[10:].min()                                  # 2 views trusted less than 4


def test_errors_name_the_argument():
    cams = camera_ring(3)
    gt = people_sequence(1, conventions=["body25b"])
    det = detect(cams, gt)
    with pytest.raises(ValueError, match=r"detections\.cameras: 'camX' not in the calibration"):
        triangulate_sequence(cams, DetectionSequence(["cam0", "camX"], {}))
    bad = DetectionSequence(det.cameras, {0: {"cam9": det.frames[0]["cam0"]}})
    with pytest.raises(ValueError, match=r"detections\.frames\[0\]: camera 'cam9' is not in detections\.cameras"):
        triangulate_sequence(cams, bad)
    bad = DetectionSequence(det.cameras, {0: {"cam0": [Person2D({"body25b": np.zeros((24, 3))})]}})
    where = r"frames\[0\]\['cam0'\]\[0\]\.keypoints\['body25b'\]: expected shape \(25, 3\)"
    with pytest.raises(ValueError, match=where):
        triangulate_sequence(cams, bad)
    with pytest.raises(ValueError, match=r"options\.inlier_threshold_px"):
        TriangulationOptions(inlier_threshold_px=0)
    with pytest.raises(TypeError, match=r"cameras\[1\]"):
        triangulate_sequence([cams[0], "cam1"], det)


# --- real captures (../shared/data/real; skipped only where that folder is absent) ---------

def _real(name):
    path = os.path.join(REAL, name)
    if not os.path.isdir(path):
        pytest.skip(f"real capture data not found at {path} (a fresh clone has no ../shared)")
    return path


def test_real_pose2sim_balancing():
    from totalcapture.io.calibration import read_calibration
    from totalcapture.io.detections_openpose import read_openpose_sequence
    from totalcapture.io.trc_file import pose2sim_trc_keypoints, read_trc
    root = _real("pose2sim_balancing")
    cams = read_calibration(os.path.join(root, "Calib_qualisys.toml"))
    det = read_openpose_sequence(os.path.join(root, "pose"), layout="BODY_25B", cameras=[c.name for c in cams])
    trc = pose2sim_trc_keypoints(read_trc(glob.glob(os.path.join(root, "pose-3d", "*.trc"))[0]))
    r = triangulate_sequence(cams, det)
    assert not r.excluded_cameras
    # The subject is seen by all four cameras in every frame (a second person by two of them).
    subject = {f: next(p for p in ps if len(p.sources) == 4) for f, ps in r.frames.items()}
    assert len(subject) == 100 and len({p.id for p in subject.values()}) == 1
    err = np.concatenate([p.reprojection_px["body25b"][p.views_used["body25b"]] for p in subject.values()])
    assert np.median(err) <= 8.0
    d = np.concatenate([np.linalg.norm(p.keypoints["body25b"][:, :3] - trc[f][0]["body25b"][:, :3], axis=1)
                        for f, p in subject.items()])
    assert np.isfinite(d).sum() > 1500 and 1000 * np.nanmean(d) <= 20.0


def test_real_caliscope_4cam():
    from totalcapture.io.calibration import read_calibration
    from totalcapture.io.detections_holistic_csv import read_holistic_xy_csv, read_holistic_xyz_csv
    root = _real("caliscope_4cam")
    hol = os.path.join(root, "recordings", "recording_1", "HOLISTIC")
    cams = read_calibration(os.path.join(root, "config.toml"))
    det = read_holistic_xy_csv(os.path.join(hol, "xy_HOLISTIC.csv"), cameras=[c.name for c in cams],
                               face_mesh=False)
    ref = read_holistic_xyz_csv(os.path.join(hol, "xyz_HOLISTIC.csv"), face_mesh=False)
    r = triangulate_sequence(cams, det)
    assert not r.excluded_cameras and all(len(ps) == 1 for ps in r.frames.values())
    d = np.concatenate([np.linalg.norm(ps[0].keypoints["mediapipe33"][:, :3] - ref[f]["mediapipe33"][:, :3], axis=1)
                        for f, ps in r.frames.items() if f in ref and "mediapipe33" in ref[f]])
    assert np.isfinite(d).sum() > 5000 and 1000 * np.nanmedian(d) <= 15.0
    err = np.concatenate([p.reprojection_px[c][p.views_used[c]] for ps in r.frames.values() for p in ps
                          for c in p.views_used])
    assert np.median(err) < 10.0


# --- camera faults on the real rigs: every camera rotated by 5 degrees about x, y and z ------

def _load_rig(name, step):
    """(cameras, detections of every step-th frame, reference {frame: (N, 3)}, convention)."""
    from totalcapture.io.calibration import read_calibration
    if name == "pose2sim":
        from totalcapture.io.detections_openpose import read_openpose_sequence
        from totalcapture.io.trc_file import pose2sim_trc_keypoints, read_trc
        root = _real("pose2sim_balancing")
        cams = read_calibration(os.path.join(root, "Calib_qualisys.toml"))
        det = read_openpose_sequence(os.path.join(root, "pose"), layout="BODY_25B", cameras=[c.name for c in cams])
        trc = pose2sim_trc_keypoints(read_trc(glob.glob(os.path.join(root, "pose-3d", "*.trc"))[0]))
        ref, conv = {f: v[0]["body25b"][:, :3] for f, v in trc.items()}, "body25b"
    else:
        from totalcapture.io.detections_holistic_csv import read_holistic_xy_csv, read_holistic_xyz_csv
        root = _real("caliscope_4cam")
        hol = os.path.join(root, "recordings", "recording_1", "HOLISTIC")
        cams = read_calibration(os.path.join(root, "config.toml"))
        det = read_holistic_xy_csv(os.path.join(hol, "xy_HOLISTIC.csv"), cameras=[c.name for c in cams],
                                   face_mesh=False)
        xyz = read_holistic_xyz_csv(os.path.join(hol, "xyz_HOLISTIC.csv"), face_mesh=False)
        ref, conv = {f: v["mediapipe33"][:, :3] for f, v in xyz.items() if "mediapipe33" in v}, "mediapipe33"
    frames = sorted(det.frames)[::step]
    det = DetectionSequence(det.cameras, {f: det.frames[f] for f in frames})
    return cams, det, ref, conv


def _subject(result, ref, conv):
    """frame -> keypoints (N, 3) of the person nearest the reference (within 0.3 m, median)."""
    out = {}
    for f, people in result.frames.items():
        if f not in ref:
            continue
        best = None
        for p in people:
            if conv in p.keypoints:
                d = np.linalg.norm(p.keypoints[conv][:, :3] - ref[f], axis=1)
                if np.isfinite(d).any() and (best is None or np.nanmedian(d) < best[0]):
                    best = (np.nanmedian(d), p.keypoints[conv][:, :3])
        if best is not None and best[0] < 0.3:
            out[f] = best[1]
    return out


def _without(det, name):
    return DetectionSequence([c for c in det.cameras if c != name],
                             {f: {c: v for c, v in views.items() if c != name} for f, views in det.frames.items()})


_RIGS: dict = {}


def _rig(name):
    """Loaded once per test session: the rig, its unperturbed result and each camera removed."""
    if name not in _RIGS:
        cams, det, ref, conv = _load_rig(name, 2 if name == "pose2sim" else 4)
        removed = {}
        for c in cams:
            r = triangulate_sequence([k for k in cams if k.name != c.name], _without(det, c.name))
            removed[c.name] = _subject(r, ref, conv)
        _RIGS[name] = (cams, det, ref, conv, removed)
    return _RIGS[name]


# caliscope's close-up webcams (subject at 0.7-1 m) disagree among themselves by 3-6 degrees of
# roll against single camera pairs; cam_0 and cam_2 rolled by +5 degrees about their optical axes
# agree *better* with cam_1 and cam_3 than unperturbed (leave-two-out roll 5.5 -> 0.6 degrees for
# cam_2), so no reference-free rule tells them from sound. See docs/triangulation.md, Limits.
_UNDETECTABLE = {("caliscope", "cam_0", "z"), ("caliscope", "cam_2", "z")}


@pytest.mark.parametrize("rig, index, axis", [(r, i, a) for r in ("pose2sim", "caliscope") for i in range(4)
                                              for a in "xyz"])
def test_real_camera_rotated_5_degrees_is_excluded(rig, index, axis):
    cams, det, ref, conv, removed = _rig(rig)
    name = cams[index].name
    if (rig, name, axis) in _UNDETECTABLE:
        pytest.xfail(f"{rig} {name} rolled +5 degrees: not distinguishable from the rig's own roll disagreement")
    bad = list(cams)
    bad[index] = rotate_camera(cams[index], 5.0, axis={"x": (1, 0, 0), "y": (0, 1, 0), "z": (0, 0, 1)}[axis])
    r = triangulate_sequence(bad, det)
    assert r.excluded_cameras == [name], (r.excluded_cameras, r.camera_check.excluded)
    assert not any(p.views_used[c][:, index].any() for ps in r.frames.values() for p in ps for c in p.views_used)
    # The rest triangulate as if the bad camera had never been there.
    got, without = _subject(r, ref, conv), removed[name]
    both = sorted(set(got) & set(without))
    assert len(both) >= 0.95 * len(without)
    diff = np.concatenate([np.linalg.norm(got[f] - without[f], axis=1) for f in both])
    assert 1000 * np.nanmedian(diff) < 5.0
    stat = np.nanmean if rig == "pose2sim" else np.nanmedian
    d_got = stat(np.concatenate([np.linalg.norm(got[f] - ref[f], axis=1) for f in both]))
    d_without = stat(np.concatenate([np.linalg.norm(without[f] - ref[f], axis=1) for f in both]))
    assert d_got <= 1.3 * d_without


@pytest.mark.parametrize("rig", ["pose2sim", "caliscope"])
def test_real_unperturbed_rigs_keep_every_camera(rig):
    cams, det, ref, conv, _ = _rig(rig)
    r = triangulate_sequence(cams, det)
    assert r.excluded_cameras == [] and r.warnings == [] and not r.camera_check.unjudged
    assert all(r.camera_check.points[c.name] >= 500 for c in cams)
    assert max(r.camera_check.rotation_deg.values()) < 6.0      # leave-one-out; confirmed faults need all subsets


def test_unjudged_cameras_are_reported():
    cams = camera_ring(4, jitter=0.1)
    gt = people_sequence(10, conventions=["body25b"], seed=11)
    det = detect(cams, gt, noise_px=1.0, seed=11)
    for f in det.frames:
        det.frames[f]["cam3"] = []                     # sees no one
    r = triangulate_sequence(cams, det)
    assert r.camera_check.unjudged.keys() == {"cam3"} and not r.excluded_cameras
    assert any("cam3" in w and "no detections" in w for w in r.warnings)
    two = triangulate_sequence(cams[:2], DetectionSequence(["cam0", "cam1"], {f: {c: v[c] for c in ("cam0", "cam1")}
                                                                              for f, v in det.frames.items()}))
    assert any("at least 3 cameras" in w for w in two.warnings)


def test_far_off_camera_matching_no_one_is_excluded():
    cams = camera_ring(5, jitter=0.1)
    gt = people_sequence(20, conventions=["body25b"], seed=12, centres=((-0.3, -0.3, 1.0), (0.5, 0.4, 1.0)))
    det = detect(cams, gt, noise_px=1.0, seed=12)
    bad = list(cams)
    bad[1] = rotate_camera(cams[1], 25.0, axis=(0, 1, 0))          # its people land far from any detection
    r = triangulate_sequence(bad, det)
    assert r.excluded_cameras == ["cam1"]
    assert all(len(r.frames[f]) == 2 for f in gt)


def test_per_video_source_ids_are_not_trusted():
    """OpenPose --tracking ids are per video: the same number is not the same person in two cameras."""
    cams = camera_ring(4, jitter=0.1)
    gt = people_sequence(8, conventions=["body25b"], seed=13, centres=((-0.4, 0.0, 1.0), (0.5, 0.3, 1.0)))
    det = detect(cams, gt, noise_px=1.0, seed=13, ids=[0, 1])
    for f in det.frames:
        for p in det.frames[f]["cam1"]:
            p.id = 1 - p.id                              # cam1's tracker numbered them the other way
    for opts in (TriangulationOptions(), TriangulationOptions(use_source_ids=True)):
        r = triangulate_sequence(cams, det, opts)
        assert not r.excluded_cameras and all(len(r.frames[f]) == 2 for f in gt)
        assert all(len(p.sources) == 4 for f in gt for p in r.frames[f])
        ids = {(int(np.argmin([np.linalg.norm(p.keypoints["body25b"][:, :3].mean(0) - np.array(c))
                               for c in ((-0.4, 0.0, 1.0), (0.5, 0.3, 1.0))])), p.id) for f in gt for p in r.frames[f]}
        assert len(ids) == 2                          # one id per person, all along


def test_real_pose2sim_ids_and_reversed_source_ids():
    from totalcapture.io.calibration import read_calibration
    from totalcapture.io.detections_openpose import read_openpose_sequence
    import copy
    root = _real("pose2sim_balancing")
    cams = read_calibration(os.path.join(root, "Calib_qualisys.toml"))
    det = read_openpose_sequence(os.path.join(root, "pose"), layout="BODY_25B", cameras=[c.name for c in cams])
    r = triangulate_sequence(cams, det)
    # Two people all along: the subject (4 cameras) and a background person (cam_01, cam_02),
    # whose visible keypoints change from frame to frame (frames 83 -> 84 moved the centroid
    # of what was triangulated by 0.65 m and used to give them a new id).
    assert {p.id for ps in r.frames.values() for p in ps} == {0, 1}
    assert all(len({p.id for p in ps}) == len(ps) for ps in r.frames.values())
    background = {f: next(p.id for p in ps if len(p.sources) == 2) for f, ps in r.frames.items()
                  if any(len(p.sources) == 2 for p in ps)}
    assert len(background) >= 90 and set(background.values()) == {1}
    # A caller triangulating frames 85:100 numbers people by first appearance there: the same here.
    part = triangulate_sequence(cams, DetectionSequence(det.cameras, {f: det.frames[f] for f in range(85, 100)}))
    assert all(sorted((p.id, len(p.sources)) for p in part.frames[f]) ==
               sorted((p.id, len(p.sources)) for p in r.frames[f]) for f in range(85, 100))
    # Per-video ids, numbered the other way round in cam_01 only: nothing excluded, both people kept.
    rev = copy.deepcopy(det)
    for f, views in rev.frames.items():
        for cam, people in views.items():
            for k, p in enumerate(people):
                p.id = len(people) - 1 - k if cam == "cam_01" else k
    for opts in (TriangulationOptions(), TriangulationOptions(use_source_ids=True)):
        q = triangulate_sequence(cams, rev, opts)
        assert q.excluded_cameras == []
        assert all(len(q.frames[f]) == len(r.frames[f]) for f in r.frames)

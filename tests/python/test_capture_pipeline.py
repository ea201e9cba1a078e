"""`totalcapture fit` on whole captures: synthetic cameras with known people (exact checks), the
real Pose2Sim and caliscope captures (the issue's figures), resuming, and bad input."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from totalcapture.cli import main as cli_main

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real"
P2S = REAL / "pose2sim_balancing"
CALISCOPE = REAL / "caliscope_4cam"


def _write_openpose(root: Path, det, layout_size: int) -> None:
    """A DetectionSequence as OpenPose JSON files, a folder per camera (the real on-disk format)."""
    for frame, views in det.frames.items():
        for cam, people in views.items():
            out = []
            for p in people:
                a = np.nan_to_num(p.keypoints["body25b"], nan=0.0)
                out.append({"person_id": [-1], "pose_keypoints_2d": a.reshape(-1).tolist(),
                            "hand_left_keypoints_2d": [], "hand_right_keypoints_2d": [], "face_keypoints_2d": []})
            folder = root / f"{cam}_json"
            folder.mkdir(parents=True, exist_ok=True)
            (folder / f"{cam}.{frame:04d}.json").write_text(json.dumps({"version": 1.3, "people": out}))


@pytest.fixture(scope="module")
def synthetic_capture(frank, tmp_path_factory):
    """Six cameras around one person moving over 4 frames; detections are exact projections."""
    from totalcapture.io.calibration import write_calibration_json
    from totalcapture.model.keypoint_regressors import keypoint_regressors, regress as reg
    from totalcapture.synthetic.camera_rig import camera_ring, detect
    from totalcapture.synthetic.frames import make_frame
    root = tmp_path_factory.mktemp("capture")
    cams = camera_ring(6, radius=3.0, height=0.5, target=(0.0, 0.0, 0.0), size=(1280, 960), focal=900.0)
    write_calibration_json(root / "calibration.json", cams)
    regs = keypoint_regressors(frank)
    base = make_frame(frank, 3, ["body25b"])
    truth = {}
    for f in range(4):
        x = base.params.copy()
        x[frank.block("translation")] += [0.03 * f, 0.0, 0.0]
        truth[f] = reg(regs["body25b"], frank.forward(x))
    det = detect(cams, {f: [{"body25b": X}] for f, X in truth.items()})
    _write_openpose(root / "pose", det, 25)
    return root, cams, truth


def test_synthetic_capture_end_to_end(frank, synthetic_capture, tmp_path):
    root, cams, truth = synthetic_capture
    out = tmp_path / "out"
    rc = cli_main(["fit", "--calibration", str(root / "calibration.json"), "--detections", str(root / "pose"),
                   "--layout", "body25b", "--out", str(out), "--model", str(frank.metadata["path"]), "--quiet"])
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames"] == 4 and summary["fits"] == 4 and summary["failed"] == 0
    tri = json.loads((out / "triangulation.json").read_text())
    assert tri["reprojection_median_px"] < 0.5          # exact projections triangulate exactly
    assert tri["excluded_cameras"] == []
    # The model generated these keypoints, so it explains every view to a few pixels.
    assert summary["reprojection_median_px"] < 4.0
    assert set(summary["reprojection_per_camera_median_px"]) == {c.name for c in cams}
    for f in range(4):
        fit = json.loads((out / "fits" / f"{f:06d}_p0.json").read_text())
        fitted = np.asarray(fit["keypoints"]["body25b"]["fitted"])
        assert np.linalg.norm(fitted - truth[f], axis=1).mean() < 0.006
        assert (out / "meshes" / f"{f:06d}_p0.ply").stat().st_size > 100_000
        assert fit["capture"]["warm_start"] == (f > 0)
    # Every file written validates against its schema.
    from totalcapture.schemas import validate
    validate(json.loads((out / "run.json").read_text()), "capture_run", "run.json")
    validate(tri, "capture_triangulation", "triangulation.json")
    for p in (out / "frames").glob("*.json"):
        validate(json.loads(p.read_text()), "capture_frame", str(p))
    assert not list(out.rglob("*.tmp"))


def test_resume_skips_finished_frames(frank, synthetic_capture, tmp_path):
    root, _, _ = synthetic_capture
    out = tmp_path / "out"
    args = ["fit", "--calibration", str(root / "calibration.json"), "--detections", str(root / "pose"),
            "--layout", "body25b", "--out", str(out), "--model", str(frank.metadata["path"]), "--quiet", "--no-meshes"]
    assert cli_main(args + ["--frames", "0:2"]) == 0            # an "interrupted" run: half the frames
    first = (out / "fits" / "000000_p0.json").read_bytes()
    (out / "frames" / "000001.json").unlink()                     # frame 1 died before its summary
    assert cli_main(args) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["frames_resumed"] == 1 and s["fits"] == 4            # frame 0 kept; 1, 2, 3 fitted
    assert (out / "fits" / "000000_p0.json").read_bytes() == first
    fit2 = json.loads((out / "fits" / "000002_p0.json").read_text())
    assert fit2["capture"]["warm_start"]                          # warm from the re-fitted frame 1


def test_identity_is_refined_over_the_first_frames_then_held(frank, synthetic_capture, tmp_path):
    root, _, _ = synthetic_capture
    args = ["fit", "--calibration", str(root / "calibration.json"), "--detections", str(root / "pose"),
            "--layout", "body25b", "--model", str(frank.metadata["path"]), "--quiet", "--no-meshes"]
    def identities(out):
        return [np.asarray(json.loads((out / "fits" / f"{f:06d}_p0.json").read_text())["parameters"]["body_identity"])
                for f in range(4)]

    assert cli_main(args + ["--out", str(tmp_path / "a"), "--identity-frames", "2"]) == 0
    ids = identities(tmp_path / "a")
    assert not np.array_equal(ids[0], ids[1])          # frame 1: warm, still refining
    assert np.array_equal(ids[1], ids[2]) and np.array_equal(ids[2], ids[3])   # then held
    assert json.loads((tmp_path / "a" / "run.json").read_text())["identity_frames"] == 2
    # Another --identity-frames is another run: resuming into the same folder is refused.
    assert cli_main(args + ["--out", str(tmp_path / "a"), "--identity-frames", "3"]) == 1
    assert cli_main(args + ["--out", str(tmp_path / "b"), "--identity-frames", "0"]) == 0
    ids = identities(tmp_path / "b")
    assert all(np.array_equal(ids[0], i) for i in ids[1:])   # held from the first fit on
    assert cli_main(args + ["--out", str(tmp_path / "c"), "--identity-frames", "-1"]) == 1


def test_workers_fit_segments_with_the_results_of_one_worker(frank, synthetic_capture, tmp_path):
    """Two worker processes write the fits one process writes for the same segments, bit for bit;
    every person starts cold at a segment's first frame and warm inside it."""
    root, _, truth = synthetic_capture
    args = ["fit", "--calibration", str(root / "calibration.json"), "--detections", str(root / "pose"),
            "--layout", "body25b", "--model", str(frank.metadata["path"]), "--quiet", "--no-meshes"]

    def fits(out):
        return [json.loads((out / "fits" / f"{f:06d}_p0.json").read_text()) for f in range(4)]

    assert cli_main(args + ["--out", str(tmp_path / "one"), "--segment-frames", "2"]) == 0
    assert cli_main(args + ["--out", str(tmp_path / "two"), "--workers", "2"]) == 0
    assert cli_main(args + ["--out", str(tmp_path / "seq")]) == 0
    one, two, seq = fits(tmp_path / "one"), fits(tmp_path / "two"), fits(tmp_path / "seq")
    for a, b in zip(one, two):
        assert a["parameters"] == b["parameters"] and a["keypoints"] == b["keypoints"]
    assert [f["capture"]["warm_start"] for f in two] == [False, True, False, True]
    assert one[1]["parameters"] == seq[1]["parameters"]          # the first segment is the sequential run's start
    for f in range(4):
        fitted = np.asarray(two[f]["keypoints"]["body25b"]["fitted"])
        assert np.linalg.norm(fitted - truth[f], axis=1).mean() < 0.006
    run = json.loads((tmp_path / "two" / "run.json").read_text())
    assert run["segments"] == [[0, 1], [2, 3]] and "segments" not in json.loads((tmp_path / "seq" / "run.json").read_text())
    s = json.loads((tmp_path / "two" / "summary.json").read_text())
    assert s["fits"] == 4 and s["workers"] == 2
    # The same segments resume each other's folder; another layout is another run.
    assert cli_main(args + ["--out", str(tmp_path / "two"), "--segment-frames", "2"]) == 0
    assert json.loads((tmp_path / "two" / "summary.json").read_text())["frames_resumed"] == 4
    assert cli_main(args + ["--out", str(tmp_path / "two")]) == 1
    assert cli_main(args + ["--out", str(tmp_path / "bad"), "--workers", "0"]) == 1


def test_a_failing_worker_is_named_by_its_frames(frank):
    from totalcapture.pipeline.frame_segments import fit_segments, segment_bounds
    from totalcapture.pipeline.people_frames import PeopleFrames
    assert segment_bounds(list(range(5)), 2, 0) == [[0, 1, 2], [3, 4]]
    assert segment_bounds(list(range(5)), 3, 2) == [[0, 1], [2, 3], [4]]
    people = PeopleFrames({f: [] for f in range(6)})

    def fit_segment(part, label):
        if 4 in part.frames:
            raise ValueError("frame 4: broken")
        return 0, 0.0
    with pytest.raises(RuntimeError, match=r"frames 4\.\.5 \(segment 3 of 3\): ValueError: frame 4: broken"):
        fit_segments(people, 2, 2, fit_segment)
    with pytest.raises(ValueError, match="workers"):
        segment_bounds([0], 0, 0)


def test_cli_says_flags_where_the_library_says_arguments_and_paths():
    from argparse import Namespace
    from totalcapture.cli import flag_names
    args = Namespace(detections="pose/", out=Path("fit_out"), keypoints3d=None, calibration="fit_out")
    assert flag_names("`frames` '9:': no frame in range", args) == "--frames '9:': no frame in range"
    assert flag_names("`videos` needs `calibration` (x)", args) == "--videos needs --calibration (x)"
    assert flag_names("pose/cam01_json/a.json: bad", args) == "--detections pose/cam01_json/a.json: bad"
    assert flag_names("poses: no such file or folder", args) == "poses: no such file or folder"
    assert flag_names("fit_out: exists and is not a folder", args) == "fit_out: exists and is not a folder"  # two flags
    assert flag_names("`unknown` stays", args) == "`unknown` stays"


def test_bad_capture_input_is_named(frank, synthetic_capture, tmp_path, capsys):
    root, _, _ = synthetic_capture
    model = ["--model", str(frank.metadata["path"]), "--quiet"]
    assert cli_main(["fit", "--detections", str(root / "pose"), "--out", str(tmp_path / "o")] + model) == 1
    assert "--detections needs --calibration" in capsys.readouterr().err
    assert cli_main(["fit", "--calibration", str(root / "calibration.json"), "--detections",
                     str(tmp_path / "nowhere"), "--out", str(tmp_path / "o")] + model) == 1
    assert "nowhere" in capsys.readouterr().err
    assert cli_main(["fit", "--calibration", str(root / "calibration.json"), "--detections", str(root / "pose"),
                     "--layout", "body25b", "--frames", "50:60", "--out", str(tmp_path / "o")] + model) == 1
    assert "--frames" in capsys.readouterr().err
    assert cli_main(["fit", "--calibration", str(root / "calibration.json"), "--detections", str(root / "pose"),
                     "--layout", "body25b", "--exclude-camera", "camX", "--out", str(tmp_path / "o")] + model) == 1
    assert "camX" in capsys.readouterr().err


@pytest.mark.skipif(not P2S.is_dir(), reason=f"real data not here: {P2S} (CI has ../shared/data/real)")
def test_pose2sim_capture(frank, tmp_path):
    """The issue's figures on the real Pose2Sim capture (all 100 frames, overlays of 2 frames)."""
    out = tmp_path / "p2s"
    rc = cli_main(["fit", "--calibration", str(P2S / "Calib_qualisys.toml"), "--detections", str(P2S / "pose"),
                   "--layout", "body25b", "--videos", str(P2S / "videos"), "--overlays", "2", "--no-meshes",
                   "--out", str(out), "--model", str(frank.metadata["path"]), "--quiet"])
    assert rc == 0
    s = json.loads((out / "summary.json").read_text())
    tri = s["triangulation"]
    assert tri["frames"] == 100 and tri["reprojection_median_px"] <= 8.0
    # Every frame has the participant fitted (a second person in the back of two views too).
    fitted_frames = set()
    for p in (out / "frames").glob("*.json"):
        rec = json.loads(p.read_text())
        if any(q["status"] == "fitted" for q in rec["people"]):
            fitted_frames.add(rec["frame"])
    assert len(fitted_frames) == 100
    assert s["reprojection_median_px"] <= 15.0
    assert len(s["overlays"]) == 8 and all((out / o).stat().st_size > 100_000 for o in s["overlays"])


@pytest.mark.skipif(not CALISCOPE.is_dir(), reason=f"real data not here: {CALISCOPE} (CI has ../shared/data/real)")
def test_caliscope_capture_body_and_hands(frank, tmp_path):
    out = tmp_path / "cal"
    rc = cli_main(["fit", "--calibration", str(CALISCOPE / "config.toml"), "--detections",
                   str(CALISCOPE / "recordings/recording_1/HOLISTIC/xy_HOLISTIC.csv"), "--frames", "0:20",
                   "--no-meshes", "--out", str(out), "--model", str(frank.metadata["path"]), "--quiet"])
    assert rc == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["fits"] == 20 and s["failed"] == 0
    rec = json.loads((out / "frames" / "000010.json").read_text())
    person = rec["people"][0]
    assert {"mediapipe33", "hand21_left", "hand21_right"} <= set(person["keypoint_residual_mm"])
    assert person["ignored_conventions"] == ["mediapipe_face_mesh"]
    # Webcam MediaPipe detections: caliscope's own points reproject at ~17 px; the fit is no worse.
    assert s["reprojection_median_px"] <= 25.0


@pytest.mark.skipif(not P2S.is_dir(), reason=f"real data not here: {P2S} (CI has ../shared/data/real)")
def test_pose2sim_faulty_camera_and_missing_frames():
    """One camera's rotation off by 5 degrees is flagged and left out without spoiling the others;
    frames missing in one camera are handled. Agreement with Pose2Sim's own triangulation (TRC)
    is the yardstick."""
    from totalcapture.io.calibration import read_calibration
    from totalcapture.io.detections_openpose import read_openpose_sequence
    from totalcapture.io.trc_file import pose2sim_trc_keypoints, read_trc
    from totalcapture.synthetic.camera_rig import rotate_camera
    from totalcapture.triangulation import triangulate_sequence
    cams = read_calibration(P2S / "Calib_qualisys.toml")
    det = read_openpose_sequence(P2S / "pose", layout="body25b", cameras=[c.name for c in cams])
    ref = pose2sim_trc_keypoints(read_trc(next((P2S / "pose-3d").glob("*.trc"))))

    def vs_trc(result) -> float:
        d = []
        for f, people in ref.items():
            p = result.person(f, 0)
            if p is None:
                continue
            a, b = p.keypoints["body25b"], people[0]["body25b"]
            ok = np.isfinite(a[:, 0]) & np.isfinite(b[:, 0])
            d.append(np.linalg.norm(a[ok, :3] - b[ok, :3], axis=1))
        return float(np.concatenate(d).mean())

    good = triangulate_sequence(cams, det)
    assert good.excluded_cameras == []
    base = vs_trc(good)
    assert base <= 0.020
    bad = [rotate_camera(c, 5.0) if c.name == "cam_02" else c for c in cams]
    off = triangulate_sequence(bad, det)
    assert off.excluded_cameras == ["cam_02"]
    # As good as if the bad camera had never been there.
    from totalcapture.cameras import DetectionSequence
    three = [c for c in cams if c.name != "cam_02"]
    det3 = DetectionSequence([c.name for c in three],
                             {f: {c: v for c, v in views.items() if c != "cam_02"} for f, views in det.frames.items()})
    without = triangulate_sequence(three, det3)
    diffs = [np.nanmax(np.abs(off.person(f, 0).keypoints["body25b"] - without.person(f, 0).keypoints["body25b"]))
             for f in range(100) if off.person(f, 0) is not None and without.person(f, 0) is not None]
    assert len(diffs) >= 95 and np.nanmedian(diffs) < 1e-3
    # cam_03 lost frames 10..29: those frames come from three cameras, the rest from four.
    for f in range(10, 30):
        det.frames[f].pop("cam_03")
    gaps = triangulate_sequence(cams, det)
    assert all(gaps.person(f, 0) is not None for f in range(100))
    assert vs_trc(gaps) <= 0.020


def test_panoptic_3d_capture_two_people(frank, tmp_path):
    """A Panoptic-layout sequence (files written here from two model people, centimetres) gives one
    fit per person and frame, each close to its own person."""
    from totalcapture.io.keypoints3d_panoptic import body_path, face_path, hand_path
    from totalcapture.synthetic.frames import make_frame
    seq = tmp_path / "seq"
    convs = ["coco19", "hand21_left", "hand21_right", "face70"]
    people = {}
    for pid, seed in ((2, 5), (7, 6)):
        f = make_frame(frank, seed, convs)
        shift = np.array([1.2 * (pid == 7), 0.0, 0.0])
        people[pid] = {c: f.clean[c] + shift for c in convs}
    for frame in (100, 101):
        def cm(a):
            return [float(v) for v in (a * 100).reshape(-1)]
        bodies = [{"id": pid, "joints19": cm(np.column_stack([kp["coco19"], np.full(19, 0.8) / 100]))}
                  for pid, kp in people.items()]
        hands = [{"id": pid, "left_hand": {"landmarks": cm(kp["hand21_left"]), "averageScore": [0.7] * 21},
                  "right_hand": {"landmarks": cm(kp["hand21_right"]), "averageScore": [0.7] * 21}}
                 for pid, kp in people.items()]
        faces = [{"id": pid, "face70": {"landmarks": cm(kp["face70"]), "averageScore": [0.7] * 70}}
                 for pid, kp in people.items()]
        for path, data in ((body_path(seq, frame), {"bodies": bodies}), (hand_path(seq, frame), {"people": hands}),
                           (face_path(seq, frame), {"people": faces})):
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(data))
    out = tmp_path / "out"
    assert cli_main(["fit", "--keypoints3d", str(seq), "--out", str(out), "--no-meshes", "--quiet",
                     "--model", str(frank.metadata["path"])]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["frames"] == 2 and s["fits"] == 4 and s["failed"] == 0
    for frame in (100, 101):
        for pid, kp in people.items():
            fit = json.loads((out / "fits" / f"{frame:06d}_p{pid}.json").read_text())
            err = np.linalg.norm(np.asarray(fit["keypoints"]["coco19"]["fitted"]) - kp["coco19"], axis=1)
            assert err.mean() < 0.01


@pytest.mark.skipif(not P2S.is_dir(), reason=f"real data not here: {P2S} (CI has ../shared/data/real)")
def test_trc_capture(frank, tmp_path):
    out = tmp_path / "trc"
    trc = next((P2S / "pose-3d").glob("*.trc"))
    assert cli_main(["fit", "--keypoints3d", str(trc), "--frames", "0:5", "--out", str(out), "--quiet",
                     "--model", str(frank.metadata["path"])]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["fits"] == 5 and s["failed"] == 0
    rec = json.loads((out / "frames" / "000003.json").read_text())
    assert rec["people"][0]["keypoint_residual_mm"]["body25b"] < 40.0   # real markers vs our definitions


def test_resume_refuses_other_inputs_and_restart_clears(frank, synthetic_capture, tmp_path, capsys):
    root, cams, _ = synthetic_capture
    out = tmp_path / "out"
    base = ["fit", "--calibration", str(root / "calibration.json"), "--detections", str(root / "pose"),
            "--layout", "body25b", "--out", str(out), "--model", str(frank.metadata["path"]), "--quiet"]
    assert cli_main(base + ["--no-meshes", "--frames", "0:2"]) == 0
    # Meshes asked for now: the frames done without them are redone, not skipped.
    assert cli_main(base + ["--frames", "0:2"]) == 0
    assert json.loads((out / "summary.json").read_text())["frames_resumed"] == 0
    assert len(list((out / "meshes").glob("*.ply"))) == 2
    # Other inputs into the same folder (a camera left out) are refused.
    assert cli_main(base + ["--no-meshes", "--exclude-camera", cams[0].name]) == 1
    assert "--restart" in capsys.readouterr().err
    assert cli_main(base + ["--restart", "--exclude-camera", cams[0].name]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["frames_resumed"] == 0 and s["fits"] == 4
    assert sorted(s["reprojection_per_camera_median_px"]) == sorted(c.name for c in cams[1:])
    assert len(list((out / "meshes").glob("*.ply"))) == 4
    tri = json.loads((out / "triangulation.json").read_text())
    assert cams[0].name not in tri["cameras"]


def test_frame_file_folder_keeps_frames_and_people(frank, synthetic_capture, tmp_path):
    """The triangulated/ folder a run writes is itself a valid --keypoints3d input."""
    root, _, truth = synthetic_capture
    out = tmp_path / "out"
    common = ["--model", str(frank.metadata["path"]), "--quiet", "--no-meshes"]
    assert cli_main(["fit", "--calibration", str(root / "calibration.json"), "--detections", str(root / "pose"),
                     "--layout", "body25b", "--out", str(out)] + common) == 0
    out2 = tmp_path / "again"
    assert cli_main(["fit", "--keypoints3d", str(out / "triangulated"), "--out", str(out2)] + common) == 0
    s = json.loads((out2 / "summary.json").read_text())
    assert s["fits"] == 4
    assert sorted(p.name for p in (out2 / "fits").glob("*.json")) == [f"{f:06d}_p0.json" for f in range(4)]


@pytest.mark.skipif(not P2S.is_dir(), reason=f"real data not here: {P2S} (CI has ../shared/data/real)")
def test_real_camera_left_out_and_videos_checked_first(frank, tmp_path, capsys):
    common = ["--calibration", str(P2S / "Calib_qualisys.toml"), "--detections", str(P2S / "pose"),
              "--layout", "body25b", "--frames", "0:3", "--no-meshes", "--quiet", "--model", str(frank.metadata["path"])]
    out = tmp_path / "x"
    assert cli_main(["fit", "--exclude-camera", "cam_02", "--out", str(out)] + common) == 0
    tri = json.loads((out / "triangulation.json").read_text())
    assert tri["cameras"] == ["cam_01", "cam_03", "cam_04"]
    # Videos that match no camera are refused before anything is fitted.
    vids = tmp_path / "vids"
    vids.mkdir()
    (vids / "left.mp4").write_bytes(b"")
    out2 = tmp_path / "y"
    assert cli_main(["fit", "--videos", str(vids), "--out", str(out2)] + common) == 1
    assert "--videos" in capsys.readouterr().err
    assert not (out2 / "fits").exists()
    # An existing file as --out is named, not a traceback.
    (tmp_path / "file").write_text("x")
    assert cli_main(["fit", "--out", str(tmp_path / "file")] + common) == 1
    assert "not a folder" in capsys.readouterr().err

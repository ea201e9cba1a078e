"""3D keypoint readers: Panoptic body/hand/face frames written here in the published layout
(Panoptic data is never committed), the real Pose2Sim TRC, TRC round trips, the Pose2Sim name
mapping, and refusal of malformed files by name."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from totalcapture.io.keypoint_mapping import convention_names, load_keypoint_mapping
from totalcapture.io.keypoints3d_panoptic import (body_path, face_path, hand_path, panoptic_frames,
                                                  read_panoptic_body3d, read_panoptic_frame,
                                                  read_panoptic_hand3d)
from totalcapture.io.trc_file import TrcData, pose2sim_trc_keypoints, read_trc, trc_keypoints, write_trc

REAL = Path(__file__).parents[2].parent / "shared/data/real"
POSE2SIM_TRC = "pose-3d/S00_P00_T01_BalancingTrial_0-100.trc"


def real(*parts: str) -> Path:
    path = REAL.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"shared real data not found at {path} (a fresh clone has no ../shared)")
    return path


# --- CMU Panoptic ---------------------------------------------------------------------------------

def _joints19(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    a = np.column_stack([rng.normal(0, 40, 19), rng.uniform(-170, 0, 19), rng.normal(0, 40, 19),
                         rng.uniform(0.2, 0.9, 19)])
    a[4, 3] = -1.0   # not reconstructed
    return a


def _part(n: int, seed: int) -> tuple[np.ndarray, dict]:
    rng = np.random.default_rng(seed)
    xyz = rng.normal(0, 30, (n, 3)) + [0, -100, 0]
    score = rng.uniform(0.3, 0.9, n)
    score[2] = 0.0                                   # no detection score
    visibility = [[1, 5, 9] for _ in range(n)]
    visibility[7] = []                               # seen by no camera
    return xyz, {"landmarks": [float(v) for v in xyz.reshape(-1)], "averageScore": score.tolist(),
                 "averageReproError": rng.uniform(1, 5, n).tolist(), "validity": [1] * n,
                 "visibility": visibility}


def _write_sequence(seq: Path, frame: int) -> dict:
    bodies = {0: _joints19(0), 3: _joints19(3)}
    hands = {0: (_part(21, 10), _part(21, 11)), 3: (_part(21, 12), None)}
    face = _part(70, 20)
    for path, data in (
        (body_path(seq, frame), {"version": 0.7, "univTime": 53541.542, "fpsType": "hd_29_97",
                                 "bodies": [{"id": i, "joints19": [float(v) for v in a.reshape(-1)]}
                                            for i, a in bodies.items()]
                                 + [{"id": -1, "joints19": [0.0] * 76}]}),
        (hand_path(seq, frame), {"version": 0.5, "people": [
            {"id": i, "left_hand": left[1], **({"right_hand": right[1]} if right else {})}
            for i, (left, right) in hands.items()]}),
        (face_path(seq, frame), {"version": 0.5, "people": [{"id": 3, "face70": face[1]}]}),
    ):
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(data))
    return {"bodies": bodies, "hands": hands, "face": face}


def test_panoptic_frame_merges_body_hands_face_in_metres(tmp_path):
    truth = _write_sequence(tmp_path, 400)
    assert body_path(tmp_path, 400).name == "body3DScene_00000400.json"
    assert hand_path(tmp_path, 400).name == "handRecon3D_hd00000400.json"
    assert face_path(tmp_path, 400).name == "faceRecon3D_hd00000400.json"
    people = read_panoptic_frame(tmp_path, 400)
    assert sorted(people) == [0, 3]                     # id -1 is left out
    assert set(people[0]) == {"coco19", "hand21_left", "hand21_right"}
    assert set(people[3]) == {"coco19", "hand21_left", "face70"}
    body = people[3]["coco19"]
    ref = truth["bodies"][3]
    assert body.shape == (19, 4) and np.isnan(body[4]).all()
    ok = np.arange(19) != 4
    np.testing.assert_allclose(body[ok, :3], ref[ok, :3] / 100)
    np.testing.assert_allclose(body[ok, 3], ref[ok, 3])
    # Panoptic's order: 0 neck, 1 nose, 2 body centre, ... as our coco19
    assert convention_names("coco19")[:3] == ("neck", "nose", "body_centre")
    (xyz, raw), _ = truth["hands"][0]
    left = people[0]["hand21_left"]
    missing = np.zeros(21, bool)
    missing[[2, 7]] = True                               # score 0; no camera
    assert np.isnan(left[missing]).all()
    np.testing.assert_allclose(left[~missing, :3], xyz[~missing] / 100)
    np.testing.assert_allclose(left[~missing, 3], np.array(raw["averageScore"])[~missing])
    face = people[3]["face70"]
    assert face.shape == (70, 4) and np.isnan(face[[2, 7]]).all()
    np.testing.assert_allclose(face[0, :3], truth["face"][0][0] / 100)
    assert panoptic_frames(tmp_path) == [400]


def test_panoptic_frame_without_hands_or_faces_and_without_anything(tmp_path):
    _write_sequence(tmp_path, 7)
    hand_path(tmp_path, 7).unlink()
    face_path(tmp_path, 7).unlink()
    people = read_panoptic_frame(tmp_path, 7)
    assert {pid: set(p) for pid, p in people.items()} == {0: {"coco19"}, 3: {"coco19"}}
    with pytest.raises(ValueError, match=r"frame 8: none of hdPose3d_stage1_coco19/body3DScene_00000008\.json"):
        read_panoptic_frame(tmp_path, 8)


@pytest.mark.parametrize("which, edit, message", [
    ("body", lambda d: d["bodies"][0]["joints19"].pop(), r"bodies/0/joints19: .* is too short"),
    ("body", lambda d: d["bodies"][1].__setitem__("id", 0), r"bodies\[1\]: id 0 appears twice"),
    ("body", lambda d: d.pop("bodies"), r"\(top level\): 'bodies' is a required property"),
    ("hand", lambda d: d["people"][0]["left_hand"]["averageScore"].pop(), r"people/0/left_hand/averageScore"),
    ("hand", lambda d: d["people"][1]["left_hand"].pop("landmarks"), r"people/1/left_hand: 'landmarks' is a required"),
])
def test_malformed_panoptic_files_name_file_and_field(tmp_path, which, edit, message):
    _write_sequence(tmp_path, 1)
    path = body_path(tmp_path, 1) if which == "body" else hand_path(tmp_path, 1)
    data = json.loads(path.read_text())
    edit(data)
    path.write_text(json.dumps(data))
    reader = read_panoptic_body3d if which == "body" else read_panoptic_hand3d
    with pytest.raises(ValueError, match=rf"{path.name}: {message}"):
        reader(path)


# --- TRC ------------------------------------------------------------------------------------------

def test_pose2sim_trc_reads_and_maps_onto_body25b():
    path = real("pose2sim_balancing", POSE2SIM_TRC)
    trc = read_trc(path)
    assert len(trc.markers) == 21 and trc.markers[:3] == ["RHip", "RKnee", "RAnkle"]
    assert trc.positions.shape == (100, 21, 3) and trc.rate == 60.0
    np.testing.assert_array_equal(trc.frames, np.arange(1, 101))
    np.testing.assert_allclose(trc.times[:2], [1 / 60, 2 / 60])
    np.testing.assert_allclose(trc.positions[0, 0], [-0.06497214796810755, 0.9015045550714222, -1.4005886926185436])
    assert np.isfinite(trc.positions).all()

    frames = pose2sim_trc_keypoints(trc)
    assert sorted(frames) == list(range(100))            # Frame# 1 is image 0 of the 0-100 range
    kp = frames[0][0]["body25b"]
    names = convention_names("body25b")
    # axes back to the cameras' Z-up world: the head is the highest point, the heels the lowest
    assert np.nanargmax(kp[:, 2]) == names.index("head_top")
    assert names[np.nanargmin(kp[:, 2])] in ("left_heel", "right_heel", "left_small_toe", "right_small_toe",
                                             "left_big_toe", "right_big_toe")
    np.testing.assert_allclose(kp[names.index("right_hip"), :3], trc.positions[0, 0][[2, 0, 1]])
    missing = {names[i] for i in np.flatnonzero(np.isnan(kp[:, 0]))}
    assert missing == {"left_eye", "right_eye", "left_ear", "right_ear"}
    assert (kp[np.isfinite(kp[:, 0]), 3] == 1.0).all()


def test_pose2sim_marker_mapping_table():
    table = load_keypoint_mapping("pose2sim_body25b_trc")
    names = convention_names("body25b")
    # the table's index is the BODY_25B id Pose2Sim gives the marker: it must be the target's position
    assert all(names[t] == names[i] for i, t in zip(table.source_index, table.target_index))
    assert table.target_index_of_name("Head") == names.index("head_top")
    with pytest.raises(ValueError, match="no source keypoint named 'REye'"):
        table.target_index_of_name("REye")


def test_trc_round_trip_in_millimetres_with_missing_markers(tmp_path):
    rng = np.random.default_rng(0)
    positions = rng.normal(0, 1, (5, 3, 3))
    positions[2, 1] = np.nan
    trc = TrcData(markers=["Nose", "Neck", "Head"], positions=positions, rate=30.0, frames=np.arange(10, 15))
    write_trc(tmp_path / "a.trc", trc, units="mm")
    back = read_trc(tmp_path / "a.trc")
    assert back.header["Units"] == "mm" and back.markers == trc.markers
    np.testing.assert_allclose(back.positions, positions, atol=1e-12)
    assert np.isnan(back.positions[2, 1]).all()
    np.testing.assert_array_equal(back.frames, trc.frames)
    np.testing.assert_allclose(back.times, trc.frames / 30.0)
    out = trc_keypoints(back, "pose2sim_body25b_trc", first_frame=0)
    assert sorted(out) == [0, 1, 2, 3, 4]
    assert np.isnan(out[2][0]["body25b"][convention_names("body25b").index("neck")]).all()
    real_trc = read_trc(real("pose2sim_balancing", POSE2SIM_TRC))
    write_trc(tmp_path / "b.trc", real_trc)
    again = read_trc(tmp_path / "b.trc")
    np.testing.assert_array_equal(again.positions, real_trc.positions)
    assert again.header == real_trc.header


def test_trc_markers_the_table_does_not_know_are_refused():
    trc = TrcData(markers=["Nose", "LeftFoot"], positions=np.zeros((1, 2, 3)), rate=60)
    with pytest.raises(ValueError, match="no source keypoint named 'LeftFoot'"):
        trc_keypoints(trc, "pose2sim_body25b_trc")


def _trc_text() -> list[str]:
    return ["PathFileType\t4\t(X/Y/Z)\tt.trc",
            "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
            "100\t100\t2\t2\tmm\t100\t1\t2",
            "Frame#\tTime\tA\t\t\tB\t\t",
            "\t\tX1\tY1\tZ1\tX2\tY2\tZ2",
            "",
            "1\t0.01\t1\t2\t3\t4\t5\t6",
            "2\t0.02\t1\t2\t3\t\t\t"]


def test_small_trc_with_a_blank_line_and_cut_trailing_fields(tmp_path):
    path = tmp_path / "t.trc"
    path.write_text("\n".join(_trc_text()) + "\n")
    trc = read_trc(path)
    np.testing.assert_allclose(trc.positions[0], [[0.001, 0.002, 0.003], [0.004, 0.005, 0.006]])
    assert np.isnan(trc.positions[1, 1]).all() and trc.markers == ["A", "B"]


@pytest.mark.parametrize("line, text, message", [
    (2, "100\t100\t2\t3\tmm\t100\t1\t2", r"NumMarkers: 3, but line 4 names 2 markers"),
    (2, "100\t100\t5\t2\tmm\t100\t1\t2", r"NumFrames: 5, but the file has 2 frame lines"),
    (2, "100\t100\t2\t2\tinch\t100\t1\t2", r"header \(lines 2-3\): Units: 'inch' is not one of \['m', 'cm', 'mm'\]"),
    (6, "1\t0.01\t1\t2\tthree\t4\t5\t6", r"line 7: column 5: expected a number, got 'three'"),
    (6, "1\t0.01\t1\t2\t3\t4\t5\t6\t7", r"line 7: 9 fields, expected 8"),
    (3, "Frame\tTime\tA\t\t\tB\t\t", r"line 4: expected 'Frame#' and 'Time' first"),
    (0, "PathFile\t4", r"line 1: expected 'PathFileType'"),
])
def test_malformed_trc_names_file_and_field(tmp_path, line, text, message):
    lines = _trc_text()
    lines[line] = text
    path = tmp_path / "t.trc"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(ValueError, match=rf"t\.trc: {message}"):
        read_trc(path)


# --- the 3D keypoints family (io/keypoints3d.py) ---------------------------------------------------

def test_keypoints3d_family_finds_the_format_and_picks_frames(tmp_path):
    from totalcapture.io.frame_file import write_frame
    from totalcapture.io.keypoints3d import FORMATS, detect_keypoints3d_format, read_keypoints3d
    assert FORMATS == ("trc", "holistic_csv", "panoptic", "frames")
    trc = real("pose2sim_balancing", POSE2SIM_TRC)
    assert detect_keypoints3d_format(trc) == "trc"
    people = read_keypoints3d(trc, frames=lambda have: have[10:13])
    assert sorted(people) == [10, 11, 12]
    np.testing.assert_array_equal(people[11][0]["body25b"], pose2sim_trc_keypoints(read_trc(trc))[11][0]["body25b"])
    assert sorted(read_keypoints3d(trc, first_frame=5))[:2] == [5, 6]          # options reach the reader
    # Panoptic: only the frames picked are read (frame 401's file is broken and not asked for)
    seq = tmp_path / "seq"
    _write_sequence(seq, 400)
    body_path(seq, 401).write_text("not JSON")
    assert detect_keypoints3d_format(seq) == "panoptic"
    people = read_keypoints3d(seq, frames=lambda have: [f for f in have if f == 400])
    assert list(people) == [400] and sorted(people[400]) == [0, 3]
    with pytest.raises(ValueError, match=r"body3DScene_00000401\.json"):
        read_keypoints3d(seq)
    frames = tmp_path / "frames"
    frames.mkdir()
    write_frame(frames / "000003_p1.json", {"body25b": np.ones((25, 4))})
    assert detect_keypoints3d_format(frames) == "frames"
    assert list(read_keypoints3d(frames)) == [3] and list(read_keypoints3d(frames)[3]) == [1]
    (tmp_path / "a.txt").write_text("x")
    with pytest.raises(ValueError, match=r"a\.txt: expected a \.trc file, a caliscope xyz_\*\.csv, a CMU "
                                         r"Panoptic sequence folder or a folder of frame files"):
        read_keypoints3d(tmp_path / "a.txt")
    with pytest.raises(ValueError, match=r"empty: no frame files \(\*\.json\) in this folder"):
        (tmp_path / "empty").mkdir()
        read_keypoints3d(tmp_path / "empty")

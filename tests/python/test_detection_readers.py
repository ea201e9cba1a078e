"""2D detection readers: the real Pose2Sim OpenPose folders and caliscope Holistic CSVs, small
OpenPose files written here (COCO18, hands, face), and refusal of malformed input by name."""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest

from totalcapture.io.detections_holistic_csv import FACE_MESH, read_holistic_xy_csv, read_holistic_xyz_csv
from totalcapture.io.detections_openpose import (frame_number, match_camera_folders, read_openpose_json,
                                                 read_openpose_sequence)
from totalcapture.io.keypoint_mapping import convention_names, load_keypoint_mapping

REAL = Path(__file__).parents[2].parent / "shared/data/real"
POSE2SIM_CAMERAS = ["cam_01", "cam_02", "cam_03", "cam_04"]
CALISCOPE_CAMERAS = ["cam_0", "cam_1", "cam_2", "cam_3"]


def real(*parts: str) -> Path:
    path = REAL.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"shared real data not found at {path} (a fresh clone has no ../shared)")
    return path


# --- OpenPose: the real Pose2Sim demo ------------------------------------------------------------

def test_pose2sim_openpose_folders_read_as_body25b():
    root = real("pose2sim_balancing", "pose")
    seq = read_openpose_sequence(root, layout="BODY_25B", cameras=POSE2SIM_CAMERAS)
    assert seq.cameras == POSE2SIM_CAMERAS and seq.frame_ids() == list(range(100))
    assert all(set(per_camera) == set(POSE2SIM_CAMERAS) for _, per_camera in seq)
    raw = json.loads((root / "cam01_json" / "cam01.0000.json").read_text())["people"]
    people = seq.frames[0]["cam_01"]
    assert len(people) == len(raw) == 2 and all(p.id is None for p in people)
    for p, r in zip(people, raw):
        assert set(p.keypoints) == {"body25b"}   # the face and hand arrays are empty in this data
        flat = np.array(r["pose_keypoints_2d"]).reshape(25, 3)
        undetected = (flat == 0).all(axis=1)
        assert np.isnan(p.keypoints["body25b"][undetected]).all()
        np.testing.assert_array_equal(p.keypoints["body25b"][~undetected], flat[~undetected])
    assert np.isnan(people[1].keypoints["body25b"][6]).all()   # (0, 0, 0) in the file
    # BODY_25B order, not BODY_25's: head top (18) above the neck (17) above the hips (11, 12)
    body = people[0].keypoints["body25b"]
    names = convention_names("body25b")
    assert body[names.index("head_top"), 1] < body[names.index("neck"), 1] < body[names.index("left_hip"), 1]


def test_openpose_25_points_need_a_layout():
    root = real("pose2sim_balancing", "pose")
    with pytest.raises(ValueError, match=r"cam01\.0000\.json: people\[0\]\.pose_keypoints_2d: 25 body points "
                                         r"fit BODY_25 and BODY_25B.*layout='BODY_25'"):
        read_openpose_sequence(root, cameras=POSE2SIM_CAMERAS)


def test_openpose_camera_folders_match_the_calibration_or_say_why():
    assert match_camera_folders(["cam01_json", "cam02_json"], ["cam_02", "cam_01"]) == \
        {"cam01_json": "cam_01", "cam02_json": "cam_02"}
    assert match_camera_folders(["Cam_1_json"], ["cam_01"]) == {"Cam_1_json": "cam_01"}
    with pytest.raises(ValueError, match=r"camera folders cam05_json match no calibration camera "
                                         r"\(cameras: cam_01, cam_02\).*folder_to_camera"):
        match_camera_folders(["cam01_json", "cam05_json"], ["cam_01", "cam_02"])
    with pytest.raises(ValueError, match="both match camera 'cam_01'"):
        match_camera_folders(["cam01_json", "cam_01"], ["cam_01"])
    root = real("pose2sim_balancing", "pose")
    with pytest.raises(ValueError, match="cam01_json, cam02_json, cam03_json, cam04_json match no calibration"):
        read_openpose_sequence(root, layout="BODY_25B", cameras=["left", "right"])
    mapping = {f"cam0{i}_json": name for i, name in zip(range(1, 5), ["a", "b", "c", "d"])}
    seq = read_openpose_sequence(root, layout="BODY_25B", folder_to_camera=mapping)
    assert seq.cameras == ["a", "b", "c", "d"] and len(seq) == 100
    with pytest.raises(ValueError, match="folder_to_camera: no camera given for folder"):
        read_openpose_sequence(root, layout="BODY_25B", folder_to_camera={"cam01_json": "a"})


# --- OpenPose: small files of the documented layout -----------------------------------------------

def _flat(points: np.ndarray) -> list[float]:
    return [float(v) for v in np.asarray(points).reshape(-1)]


def _person(body, face=(), left=(), right=(), pid=-1):
    return {"person_id": [pid], "pose_keypoints_2d": _flat(body), "face_keypoints_2d": _flat(face),
            "hand_left_keypoints_2d": _flat(left), "hand_right_keypoints_2d": _flat(right),
            "pose_keypoints_3d": [], "face_keypoints_3d": [], "hand_left_keypoints_3d": [],
            "hand_right_keypoints_3d": []}


def _write(path: Path, people) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"version": 1.3, "people": people}))
    return path


def _points(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(0, 1000, n), rng.uniform(0, 800, n), rng.uniform(0.2, 1, n)])


def test_openpose_coco18_maps_by_name_and_parts_are_read(tmp_path):
    body, face, left, right = _points(18, 1), _points(70, 2), _points(21, 3), _points(21, 4)
    body[5] = 0          # undetected (0, 0, 0)
    left[3, 2] = 0       # confidence 0
    path = _write(tmp_path / "video_000000000042_keypoints.json",
                  [_person(body, face, left, right, pid=3), _person(_points(18, 5))])
    assert frame_number(path) == 42
    p, q = read_openpose_json(path)      # 18 points: COCO, inferred
    assert p.id == 3 and q.id is None
    assert set(p.keypoints) == {"coco19", "face70", "hand21_left", "hand21_right"} and set(q.keypoints) == {"coco19"}
    coco19 = convention_names("coco19")
    table = load_keypoint_mapping("openpose_coco18")
    assert sorted(table.target_index) == sorted(set(range(19)) - {coco19.index("body_centre")})
    for i, t in zip(table.source_index, table.target_index):
        if i == 5:
            assert np.isnan(p.keypoints["coco19"][t]).all()
        else:
            np.testing.assert_array_equal(p.keypoints["coco19"][t], body[i])
    np.testing.assert_array_equal(p.keypoints["coco19"][coco19.index("neck")], body[1])      # COCO18 1 = Neck
    np.testing.assert_array_equal(p.keypoints["coco19"][coco19.index("left_eye")], body[15])  # COCO18 15 = LEye
    assert np.isnan(p.keypoints["coco19"][coco19.index("body_centre")]).all()
    np.testing.assert_array_equal(p.keypoints["face70"], face)
    np.testing.assert_array_equal(p.keypoints["hand21_right"], right)
    assert np.isnan(p.keypoints["hand21_left"][3]).all() and np.isfinite(p.keypoints["hand21_left"][4]).all()


def test_openpose_sequence_with_a_missing_frame_and_an_empty_one(tmp_path):
    for cam in ("camA_json", "camB_json"):
        for f in range(3):
            if cam == "camB_json" and f == 1:
                continue   # camera B has no file for frame 1
            people = [] if (cam, f) == ("camA_json", 2) else [_person(_points(25, f))]
            _write(tmp_path / cam / f"{cam[:4]}.{f:04d}.json", people)
    seq = read_openpose_sequence(tmp_path, layout="BODY_25")
    assert seq.cameras == ["camA", "camB"] and seq.frame_ids() == [0, 1, 2]
    assert set(seq.frames[1]) == {"camA"}
    assert seq.frames[2]["camA"] == [] and len(seq.frames[2]["camB"]) == 1
    assert set(seq.frames[0]["camA"][0].keypoints) == {"body25"}
    (tmp_path / "camA_json" / "camA.0000b.json").write_text((tmp_path / "camA_json" / "camA.0000.json").read_text())
    with pytest.raises(ValueError, match=r"camA\.0000b\.json: frame 0 again \(also camA\.0000\.json\)"):
        read_openpose_sequence(tmp_path, layout="BODY_25")


@pytest.mark.parametrize("people, layout, message", [
    ([_person(_points(18, 0))], "BODY_25B",
     r"people\[0\]\.pose_keypoints_2d: expected 75 numbers \(25 x 3, BODY_25B\), got 54"),
    ([_person(_points(25, 0)), _person(_points(25, 1), left=_points(20, 2))], "BODY_25",
     r"people\[1\]\.hand_left_keypoints_2d: expected 63 numbers \(21 x 3, hand21_left\), got 60"),
    ([_person(_points(25, 0), face=_points(68, 1))], "BODY_25",
     r"people\[0\]\.face_keypoints_2d: expected 210 numbers \(70 x 3, face70\), got 204"),
    ([_person(_points(19, 0))], None, r"people\[0\]\.pose_keypoints_2d: 19 body points is no supported layout"),
    ([{"person_id": [-1], "pose_keypoints_2d": [1, 2, "x"]}], None, r"people/0/pose_keypoints_2d/2: 'x' is not"),
    ([{"person_id": [-1]}], None, r"people/0: 'pose_keypoints_2d' is a required property"),
])
def test_malformed_openpose_files_name_file_and_field(tmp_path, people, layout, message):
    path = _write(tmp_path / "cam01.0003.json", people)
    with pytest.raises(ValueError, match=rf"cam01\.0003\.json: {message}"):
        read_openpose_json(path, layout)


def test_unknown_openpose_layout_is_refused(tmp_path):
    path = _write(tmp_path / "cam01.0003.json", [_person(_points(25, 0))])
    with pytest.raises(ValueError, match=r"layout: expected one of BODY_25, BODY_25B, COCO .*got 'BODY_135'"):
        read_openpose_json(path, "BODY_135")


def test_not_json_is_refused_by_name(tmp_path):
    (tmp_path / "c.0001.json").write_text("{ nope")
    with pytest.raises(ValueError, match=r"c\.0001\.json: not valid JSON"):
        read_openpose_json(tmp_path / "c.0001.json")


# --- caliscope Holistic CSVs -----------------------------------------------------------------------

def _holistic_folder() -> Path:
    return real("caliscope_4cam", "recordings", "recording_1", "HOLISTIC")


def test_openpose_json_written_reads_back(tmp_path):
    from totalcapture.cameras.detections import Person2D
    from totalcapture.io.detections_openpose import openpose_file_path, write_openpose_json
    rng = np.random.default_rng(0)
    body = np.concatenate([rng.uniform(10, 600, size=(25, 2)), rng.uniform(0.1, 1, size=(25, 1))], axis=1)
    body[[3, 17]] = np.nan                                     # undetected points
    hand = np.concatenate([rng.uniform(10, 600, size=(21, 2)), np.full((21, 1), 0.5)], axis=1)
    for layout, conv in (("BODY_25", "body25"), ("BODY_25B", "body25b")):
        path = openpose_file_path(tmp_path / layout, "cam01", 42)
        write_openpose_json(path, [Person2D({conv: body, "hand21_right": hand}), Person2D({conv: body}, id=3)], layout)
        assert path.name == "cam01_000000000042_keypoints.json" and path.parent.name == "cam01_json"
        people = read_openpose_json(path, layout)
        assert [p.id for p in people] == [None, 3]
        np.testing.assert_allclose(people[0].keypoints[conv], body, atol=5e-5)     # NaN rows where NaN
        np.testing.assert_allclose(people[0].keypoints["hand21_right"], hand, atol=5e-5)
        assert set(people[1].keypoints) == {conv}
        seq = read_openpose_sequence(tmp_path / layout, layout=layout, cameras=["cam01"])
        assert seq.frame_ids() == [42]
    with pytest.raises(ValueError, match="mapping"):
        write_openpose_json(tmp_path / "x.json", [Person2D({"coco19": body[:19]})], "COCO")


def test_caliscope_holistic_xy_csv():
    path = _holistic_folder() / "xy_HOLISTIC.csv"
    start = time.perf_counter()
    seq = read_holistic_xy_csv(path, cameras=CALISCOPE_CAMERAS)
    seconds = time.perf_counter() - start
    print(f"xy_HOLISTIC.csv (64270 rows): {seconds:.2f} s")   # speed is bench_capture's to measure, not a test's
    assert seq.cameras == CALISCOPE_CAMERAS and seq.frame_ids() == list(range(267))
    assert sum(len(per_camera) for _, per_camera in seq) == 1062   # 267 frames x 4 ports, a few empty
    # the first rows: sync 0, port 0, points 0 and 1 at (520, 193), (555, 142)
    pose = seq.frames[0]["cam_0"][0].keypoints["mediapipe33"]
    np.testing.assert_array_equal(pose[:2], [[520, 193, 1.0], [555, 142, 1.0]])
    convs = {c for _, per_camera in seq for people in per_camera.values() for c in people[0].keypoints}
    assert convs == {"mediapipe33", "hand21_right", "hand21_left", FACE_MESH}
    kp = seq.frames[0]["cam_2"][0].keypoints
    assert kp["hand21_right"].shape == (21, 3) and kp[FACE_MESH].shape == (478, 3)
    present = np.isfinite(kp[FACE_MESH][:, 0])
    assert 0 < present.sum() < 10 and (kp[FACE_MESH][present, 2] == 1.0).all()
    # every row of the file is one finite point of the result
    assert sum(np.isfinite(a[:, 0]).sum() for _, per_camera in seq for people in per_camera.values()
               for a in people[0].keypoints.values()) == 64270
    no_face = read_holistic_xy_csv(path, face_mesh=False)
    assert all(FACE_MESH not in people[0].keypoints for _, pc in no_face for people in pc.values())


def test_caliscope_holistic_xyz_csv_hands_are_on_the_right_wrists():
    frames = read_holistic_xyz_csv(_holistic_folder() / "xyz_HOLISTIC.csv")
    assert sorted(frames) == list(range(267))
    assert frames[0]["mediapipe33"].shape == (33, 4)
    np.testing.assert_allclose(frames[0]["mediapipe33"][0], [0.299450772959771, 0.03632778785795868,
                                                            1.0272847919337913, 1.0])
    names = convention_names("mediapipe33")
    near = {"hand21_right": [], "hand21_left": []}
    for kp in frames.values():
        for hand in near:
            if hand in kp:
                wrist = kp[hand][convention_names(hand).index("wrist"), :3]
                d = {side: np.linalg.norm(wrist - kp["mediapipe33"][names.index(f"{side}_wrist"), :3])
                     for side in ("left", "right")}
                near[hand].append(d["right"] < d["left"])
    # caliscope's block 100 is the subject's right hand, block 200 the left one
    assert np.mean(near["hand21_right"]) > 0.9 and np.mean(near["hand21_left"]) < 0.35
    assert len(near["hand21_right"]) > 150 and len(near["hand21_left"]) > 150


XY_HEADER = "sync_index,port,frame_index,frame_time,point_id,img_loc_x,img_loc_y,obj_loc_x,obj_loc_y\n"


@pytest.mark.parametrize("body, cameras, message", [
    ("0,0,0,1.5,0,520,193,,\n0,0,0,1.5,1,5x5,142,,\n", None, r"line 3: img_loc_x: expected a number, got '5x5'"),
    ("0,0,0,1.5,0,520,193,,\n0,0,0,1.5,45,555,142,,\n", None, r"line 3: point_id: 45 is not a Holistic point id"),
    ("0,0,0,1.5,0,520,193,,\n0,0,0,1.5,0,555,142,,\n", None,
     r"lines 2 and 3: the same \(sync_index, port, point_id\) twice"),
    ("0,0,0,1.5,0,520,193,,\n0,7,0,1.5,0,555,142,,\n", ["cam_0"], r"port: cam_7 not among the calibration's cameras"),
    ("0,0,0,1.5,0,520\n", None, r"line 2: 6 fields, expected 9"),
    ("0,-1,0,1.5,0,520,193,,\n", None, r"line 2: port: expected a whole number >= 0, got -1"),
    ("", None, r"no data rows"),
])
def test_malformed_holistic_csv_names_file_line_and_field(tmp_path, body, cameras, message):
    path = tmp_path / "xy_HOLISTIC.csv"
    path.write_text(XY_HEADER + body)
    with pytest.raises(ValueError, match=rf"xy_HOLISTIC\.csv: {message}"):
        read_holistic_xy_csv(path, cameras=cameras)


def test_holistic_csv_without_the_columns_is_refused(tmp_path):
    path = tmp_path / "xyz_HOLISTIC.csv"
    path.write_text("sync_index,point_id,x,y,z\n0,0,1,2,3\n")
    with pytest.raises(ValueError, match=r"xyz_HOLISTIC\.csv: header: no column x_coord, y_coord, z_coord"):
        read_holistic_xyz_csv(path)


# --- the detections family (io/detections.py) ------------------------------------------------------

def test_detections_family_finds_the_format_from_the_path(tmp_path):
    from totalcapture.io.detections import FORMATS, detect_detections_format, read_detections
    pose = real("pose2sim_balancing", "pose")
    csv = _holistic_folder() / "xy_HOLISTIC.csv"
    assert FORMATS == ("openpose", "holistic_csv")
    assert detect_detections_format(pose) == "openpose" and detect_detections_format(csv) == "holistic_csv"
    seq = read_detections(pose, cameras=POSE2SIM_CAMERAS, layout="BODY_25B")
    direct = read_openpose_sequence(pose, layout="BODY_25B", cameras=POSE2SIM_CAMERAS)
    assert seq.cameras == direct.cameras and seq.frame_ids() == direct.frame_ids()
    np.testing.assert_array_equal(seq.frames[7]["cam_02"][0].keypoints["body25b"],
                                  direct.frames[7]["cam_02"][0].keypoints["body25b"])
    assert read_detections(csv, cameras=CALISCOPE_CAMERAS, face_mesh=False).cameras == CALISCOPE_CAMERAS
    (tmp_path / "notes.txt").write_text("x")
    with pytest.raises(ValueError, match=r"notes\.txt: expected a folder of OpenPose JSON folders .* or a "
                                         r"MediaPipe Holistic xy_\*\.csv"):
        read_detections(tmp_path / "notes.txt")
    with pytest.raises(ValueError, match=r"nowhere: no such file or folder"):
        read_detections(tmp_path / "nowhere")
    with pytest.raises(ValueError, match=r"format: expected one of openpose, holistic_csv, got 'yolo'"):
        read_detections(pose, format="yolo")

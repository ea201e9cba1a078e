"""Calibration readers: real caliscope and Pose2Sim files checked against their own reference
points, Panoptic and OpenCV YAML files written here in the documented layouts, our JSON round
trip, format detection, and refusal of malformed files with the file and field named."""
from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import cv2
import numpy as np
import pytest

from totalcapture.cameras import Camera
from totalcapture.io.calibration import (detect_calibration_format, read_calibration, read_calibration_json,
                                         write_calibration_json)
from totalcapture.io.calibration_opencv import read_opencv_calibration
from totalcapture.io.calibration_panoptic import read_panoptic_calibration
from totalcapture.io.calibration_toml import read_caliscope_toml, read_pose2sim_toml
from totalcapture.io.detections_holistic_csv import read_holistic_xy_csv, read_holistic_xyz_csv
from totalcapture.io.detections_openpose import read_openpose_sequence
from totalcapture.io.trc_file import pose2sim_trc_keypoints, read_trc

REAL = Path(__file__).parents[2].parent / "shared/data/real"


def real(*parts: str) -> Path:
    path = REAL.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"shared real data not found at {path} (a fresh clone has no ../shared)")
    return path


def _rotation(seed: int) -> np.ndarray:
    return cv2.Rodrigues(np.random.default_rng(seed).normal(size=3))[0]


# --- caliscope -----------------------------------------------------------------------------------

def _holistic_reprojection(cameras: list[Camera]) -> dict[str, np.ndarray]:
    """Per camera: pixel distances between caliscope's own 3D points projected and its 2D points."""
    folder = real("caliscope_4cam", "recordings", "recording_1", "HOLISTIC")
    xy = read_holistic_xy_csv(folder / "xy_HOLISTIC.csv", cameras=[c.name for c in cameras])
    xyz = read_holistic_xyz_csv(folder / "xyz_HOLISTIC.csv")
    out = {}
    for cam in cameras:
        errs = []
        for frame, per_camera in xy:
            if cam.name not in per_camera or frame not in xyz:
                continue
            for conv, uvc in per_camera[cam.name][0].keypoints.items():
                if conv in xyz[frame]:
                    e = np.linalg.norm(cam.project(xyz[frame][conv][:, :3]) - uvc[:, :2], axis=1)
                    errs.append(e[np.isfinite(e)])
        out[cam.name] = np.concatenate(errs)
    return out


def test_caliscope_config_reads_as_written_and_reprojects_its_own_points():
    path = real("caliscope_4cam", "config.toml")
    cameras = read_caliscope_toml(path)
    assert [c.name for c in cameras] == ["cam_0", "cam_1", "cam_2", "cam_3"]
    assert all(c.size == (1280, 720) and c.dist.size == 5 for c in cameras)
    c0 = cameras[0]
    assert c0.meta == {"port": 0, "error": 0.19, "ignore": False, "rotation_count": 0}
    np.testing.assert_allclose(c0.K[0], [894.5288733178912, 0.0, 624.011791468827])
    np.testing.assert_allclose(c0.t, [-0.6425176710599999, 0.2628680995431283, 1.4515383168392715])
    np.testing.assert_allclose(c0.R[1], [-0.9915778577174362, -0.0954406312087065, -0.0875467760627629])

    errors = _holistic_reprojection(cameras)
    medians = {name: float(np.median(e)) for name, e in errors.items()}
    overall = float(np.median(np.concatenate(list(errors.values()))))
    print(f"caliscope xyz -> xy reprojection median px: overall {overall:.1f}, per camera {medians}")
    # Noisy webcam MediaPipe: caliscope's own points reproject ~16 px median (data README).
    assert overall < 25 and all(m < 30 for m in medians.values())
    assert sum(e.size for e in errors.values()) > 50000

    # The check can fail: cameras read with each other's extrinsics miss by far more.
    wrong = [Camera(c.name, c.K, c.dist, o.R, o.t, c.size) for c, o in zip(cameras, cameras[1:] + cameras[:1])]
    assert np.median(np.concatenate(list(_holistic_reprojection(wrong).values()))) > 10 * overall


def test_caliscope_ignored_cameras_are_left_out_unless_asked(tmp_path):
    text = real("caliscope_4cam", "config.toml").read_text()
    head, rest = text.split("[cam_1]", 1)
    rest = rest.replace("ignore = false", "ignore = true", 1)
    path = tmp_path / "config.toml"
    path.write_text(head + "[cam_1]" + rest)
    assert [c.name for c in read_caliscope_toml(path)] == ["cam_0", "cam_2", "cam_3"]
    assert [c.name for c in read_caliscope_toml(path, include_ignored=True)] == ["cam_0", "cam_1", "cam_2", "cam_3"]


# --- Pose2Sim ------------------------------------------------------------------------------------

def test_pose2sim_calibration_matches_the_qualisys_export():
    cameras = read_pose2sim_toml(real("pose2sim_balancing", "Calib_qualisys.toml"))
    assert [c.name for c in cameras] == ["cam_01", "cam_02", "cam_03", "cam_04"]
    assert all(c.size == (1088, 1920) and c.dist.size == 4 for c in cameras)
    # Calib.qca.txt is the original Qualisys file: camera positions in mm, an independent check
    # of the Rodrigues rotation and translation Pose2Sim wrote.
    root = ET.parse(real("pose2sim_balancing", "Calib.qca.txt")).getroot()
    qca = {cam.get("serial"): np.array([float(cam.find("transform").get(a)) for a in "xyz"]) / 1000
           for cam in root.iter("camera")}
    for c in cameras:
        np.testing.assert_allclose(c.centre, qca[c.name], atol=1e-3)


def test_pose2sim_cameras_project_the_trc_onto_the_openpose_detections():
    base = real("pose2sim_balancing")
    cameras = read_pose2sim_toml(base / "Calib_qualisys.toml")
    detections = read_openpose_sequence(base / "pose", layout="BODY_25B", cameras=[c.name for c in cameras])
    trc = pose2sim_trc_keypoints(read_trc(base / "pose-3d" / "S00_P00_T01_BalancingTrial_0-100.trc"))
    assert sorted(trc) == detections.frame_ids()
    per_camera = {}
    for cam in cameras:
        errs = []
        for frame, people in trc.items():
            uv = cam.project(people[0]["body25b"][:, :3])
            # the frame may show a second person: the subject is the best-fitting detection
            best = min((np.linalg.norm(uv - p.keypoints["body25b"][:, :2], axis=1)
                        for p in detections.frames[frame].get(cam.name, [])),
                       key=lambda e: np.nanmedian(e))
            errs.append(best[np.isfinite(best)])
        per_camera[cam.name] = float(np.median(np.concatenate(errs)))
    overall = float(np.median(list(per_camera.values())))
    print(f"Pose2Sim TRC -> OpenPose reprojection median px per camera: {per_camera}")
    # Pose2Sim's triangulation (not ground truth) lands ~8-18 px from the detections in 1920 px
    # portrait images; a wrong axis order or camera lands hundreds of px away.
    assert all(m < 25 for m in per_camera.values()) and overall < 15


def test_pose2sim_fisheye_is_refused(tmp_path):
    text = real("pose2sim_balancing", "Calib_qualisys.toml").read_text()
    path = tmp_path / "Calib.toml"
    path.write_text(text.replace("fisheye = false", "fisheye = true", 1))
    with pytest.raises(ValueError, match=r"Calib\.toml: cam_01: fisheye: true is not supported"):
        read_pose2sim_toml(path)


# --- CMU Panoptic (written here in the published layout: Panoptic data is never committed) -----

def _panoptic_camera(name, kind, panel, node, seed, size=(1920, 1080)):
    R = _rotation(seed)
    t_cm = np.array([10.0 * seed, -25.0, 280.0 + seed])
    return {"name": name, "type": kind, "resolution": list(size), "panel": panel, "node": node,
            "K": [[1600.0 + seed, 0, 950.0], [0, 1601.0, 540.0], [0, 0, 1]],
            "distCoef": [-0.2, 0.15, 1e-4, -2e-4, 0.05], "R": R.tolist(),
            "t": [[v] for v in t_cm]}


def _panoptic_file(tmp_path) -> Path:
    cams = [_panoptic_camera("00_00", "hd", 0, 0, 1), _panoptic_camera("00_01", "hd", 0, 1, 2),
            _panoptic_camera("01_01", "vga", 1, 1, 3, size=(640, 480)),
            _panoptic_camera("50_01", "kinect-color", 50, 1, 4)]
    path = tmp_path / "calibration_160422_haggling1.json"
    path.write_text(json.dumps({"calibDataSource": "160422_calib", "cameras": cams}))
    return path


def test_panoptic_calibration_converts_centimetres_and_filters_types(tmp_path):
    path = _panoptic_file(tmp_path)
    cameras = read_panoptic_calibration(path)
    assert [c.name for c in cameras] == ["00_00", "00_01", "01_01", "50_01"]
    assert cameras[2].meta == {"type": "vga", "panel": 1, "node": 1} and cameras[2].size == (640, 480)
    raw = json.loads(path.read_text())["cameras"][1]
    cam = cameras[1]
    np.testing.assert_allclose(cam.t, np.ravel(raw["t"]) / 100)
    # A point given in centimetres projects through the raw numbers as through the camera in metres.
    X_cm = np.array([30.0, -120.0, 40.0])
    x = np.array(raw["K"]) @ (np.array(raw["R"]) @ X_cm + np.ravel(raw["t"]))
    uv0 = cv2.projectPoints(X_cm[None], cv2.Rodrigues(np.array(raw["R"]))[0], np.ravel(raw["t"]),
                            np.array(raw["K"]), np.array(raw["distCoef"]))[0].reshape(2)
    np.testing.assert_allclose(cam.project(X_cm[None] / 100)[0], uv0, atol=1e-6)
    assert np.linalg.norm(uv0 - x[:2] / x[2]) > 0.1   # distortion is applied, not dropped
    assert [c.name for c in read_panoptic_calibration(path, types=["hd"])] == ["00_00", "00_01"]
    assert [c.name for c in read_calibration(path, types=["kinect-color", "vga"])] == ["01_01", "50_01"]
    with pytest.raises(ValueError, match="no camera of type depth"):
        read_panoptic_calibration(path, types=["depth"])


# --- OpenCV FileStorage YAML (EasyMocap's intri.yml / extri.yml) ----------------------------------

def _write_opencv_pair(folder: Path, cameras: dict, rvec=True, rot=True, size=True) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    intri = cv2.FileStorage(str(folder / "intri.yml"), cv2.FILE_STORAGE_WRITE)
    extri = cv2.FileStorage(str(folder / "extri.yml"), cv2.FILE_STORAGE_WRITE)
    for fs in (intri, extri):
        fs.startWriteStruct("names", cv2.FileNode_SEQ)
        for name in cameras:
            fs.write("", name)
        fs.endWriteStruct()
    for name, c in cameras.items():
        intri.write(f"K_{name}", c["K"])
        intri.write(f"dist_{name}", c["dist"].reshape(1, -1))
        if size:
            intri.write(f"H_{name}", int(c["size"][1]))
            intri.write(f"W_{name}", int(c["size"][0]))
        if rvec:
            extri.write(f"R_{name}", cv2.Rodrigues(c["R"])[0])
        if rot:
            extri.write(f"Rot_{name}", c.get("Rot", c["R"]))
        if c["t"] is not None:
            extri.write(f"T_{name}", c["t"].reshape(3, 1))
    intri.release()
    extri.release()


def _opencv_cameras():
    return {name: {"K": np.array([[1000.0 + i, 0, 640], [0, 1002.0, 360], [0, 0, 1]]),
                   "dist": np.array([0.1, -0.05, 0.001, 0.002, 0.01]), "R": _rotation(10 + i),
                   "t": np.array([0.1 * i, 0.2, 3.0]), "size": (1280, 720)}
            for i, name in enumerate(["01", "02", "03"])}


def test_opencv_yaml_pair_reads_back(tmp_path):
    cams = _opencv_cameras()
    _write_opencv_pair(tmp_path / "calib", cams)
    assert detect_calibration_format(tmp_path / "calib") == "opencv"
    assert detect_calibration_format(tmp_path / "calib" / "intri.yml") == "opencv"
    for source in (tmp_path / "calib", tmp_path / "calib" / "intri.yml", tmp_path / "calib" / "extri.yml"):
        cameras = read_calibration(source)
        assert [c.name for c in cameras] == ["01", "02", "03"]
        for c in cameras:
            ref = cams[c.name]
            np.testing.assert_allclose(c.K, ref["K"])
            np.testing.assert_allclose(c.dist, ref["dist"])
            np.testing.assert_allclose(c.R, ref["R"], atol=1e-12)
            np.testing.assert_allclose(c.t, ref["t"])
            assert c.size == (1280, 720) and c.meta["size_from"] == "file"


def test_opencv_yaml_without_sizes_or_rodrigues(tmp_path):
    cams = _opencv_cameras()
    _write_opencv_pair(tmp_path, cams, rvec=False, size=False)
    cameras = read_opencv_calibration(tmp_path, units="millimetre")
    np.testing.assert_allclose(cameras[0].R, cams["01"]["R"])
    np.testing.assert_allclose(cameras[1].t, cams["02"]["t"] / 1000)
    assert cameras[0].size == (1280, 720) and cameras[0].meta["size_from"] == "principal point"
    given = read_opencv_calibration(tmp_path, image_size={"01": (1920, 1080), "02": (10, 10), "03": (5, 5)})
    assert given[0].size == (1920, 1080) and given[0].meta["size_from"] == "argument"


def test_opencv_yaml_as_easymocap_writes_it(tmp_path):
    """EasyMocap writes the YAML text itself (CRLF, quoted names, 1x5 dist, 3x1 R_ and T_)."""
    R = _rotation(3)
    rvec = cv2.Rodrigues(R)[0].ravel()

    def mat(key, a):
        a = np.atleast_2d(a)
        return [f"{key}: !!opencv-matrix", f"  rows: {a.shape[0]}", f"  cols: {a.shape[1]}", "  dt: d",
                "  data: [" + ", ".join(f"{v:.6f}" for v in a.ravel()) + "]"]

    intri = ["%YAML:1.0", "---", "names:", '  - "cam_a"']
    intri += mat("K_cam_a", [[1200, 0, 960], [0, 1200, 540], [0, 0, 1]]) + mat("dist_cam_a", [[0.01, 0, 0, 0, 0]])
    extri = ["%YAML:1.0", "---", "names:", '  - "cam_a"']
    extri += mat("R_cam_a", rvec.reshape(3, 1)) + mat("Rot_cam_a", R) + mat("T_cam_a", [[0.5], [-0.25], [2.0]])
    (tmp_path / "intri.yml").write_bytes("\r\n".join(intri).encode() + b"\r\n")
    (tmp_path / "extri.yml").write_bytes("\r\n".join(extri).encode() + b"\r\n")
    (cam,) = read_calibration(tmp_path / "intri.yml")
    assert cam.name == "cam_a" and cam.size == (1920, 1080)
    np.testing.assert_allclose(cam.R, R, atol=1e-5)
    np.testing.assert_allclose(cam.t, [0.5, -0.25, 2.0])


@pytest.mark.parametrize("edit, file, field", [
    (lambda c: c.update(Rot=cv2.Rodrigues(np.array([0.3, 0.0, 0.0]))[0] @ c["R"]), "extri.yml",
     "Rot_02: disagrees with R_02"),
    (lambda c: c.update(t=None), "extri.yml", "T_02: missing"),
    (lambda c: c.update(K=c["K"][:2]), "intri.yml", "K_02: expected a 3x3 intrinsic matrix, got a 2x3"),
    (lambda c: c.update(dist=np.zeros(3)), "intri.yml", "dist_02: expected 1xN or Nx1"),
])
def test_opencv_yaml_errors_name_file_and_field(tmp_path, edit, file, field):
    cams = _opencv_cameras()
    edit(cams["02"])
    _write_opencv_pair(tmp_path, cams)
    with pytest.raises(ValueError, match=f"{file}: {field}"):
        read_opencv_calibration(tmp_path)


# --- our calibration JSON, detection, malformed files ---------------------------------------------

def test_calibration_json_round_trip_and_detection(tmp_path):
    sources = {"caliscope": real("caliscope_4cam", "config.toml"),
               "pose2sim": real("pose2sim_balancing", "Calib_qualisys.toml"),
               "panoptic": _panoptic_file(tmp_path)}
    for fmt, path in sources.items():
        assert detect_calibration_format(path) == fmt
        cameras = read_calibration(path)
        out = tmp_path / f"{fmt}.json"
        write_calibration_json(out, cameras, source=str(path))
        assert detect_calibration_format(out) == "totalcapture"
        back = read_calibration(out)
        assert [c.name for c in back] == [c.name for c in cameras]
        for a, b in zip(cameras, back):
            for attr in ("K", "dist", "R", "t"):
                np.testing.assert_array_equal(getattr(a, attr), getattr(b, attr))
            assert a.size == b.size and a.meta == b.meta
    data = json.loads((tmp_path / "panoptic.json").read_text())
    data["units"] = "centimetre"
    (tmp_path / "cm.json").write_text(json.dumps(data))
    np.testing.assert_allclose(read_calibration_json(tmp_path / "cm.json")[0].t,
                               np.array(data["cameras"][0]["t"]) / 100)


def _edit_json(path: Path, edit) -> Path:
    data = json.loads(path.read_text())
    edit(data)
    out = path.with_name("edited_" + path.name)
    out.write_text(json.dumps(data))
    return out


@pytest.mark.parametrize("edit, field", [
    (lambda d: d["cameras"][1].pop("K"), "cameras/1: 'K' is a required property"),
    (lambda d: d["cameras"][0].__setitem__("t", [[1.0], [2.0]]), "cameras/0/t"),
    (lambda d: d["cameras"][2].__setitem__("distCoef", "none"), "cameras/2/distCoef"),
    (lambda d: d["cameras"][0].__setitem__("R", [[1, 0, 0], [0, 1, 0], [0, 0, 2]]),
     "cameras/0: camera '00_00': R: not a rotation"),
    (lambda d: d["cameras"][3].__setitem__("name", "00_00"), "camera name '00_00' appears twice"),
])
def test_malformed_panoptic_calibration_names_file_and_field(tmp_path, edit, field):
    path = _edit_json(_panoptic_file(tmp_path), edit)
    with pytest.raises(ValueError) as err:
        read_calibration(path)
    assert path.name in str(err.value) and field in str(err.value)


@pytest.mark.parametrize("old, new, message", [
    ("matrix = [ [ 894.5288733178912", "matriz = [ [ 894.5288733178912", "cam_0: 'matrix' is a required property"),
    ("size = [ 1280, 720,]", "size = [ 1280,]", "cam_0/size: [1280] is too short"),
    ("port = 1\n", "port = 2\n", "cam_1: port: 2 does not match the table name 'cam_1'"),
    ("translation = [ -0.6425176710599999, 0.2628680995431283, 1.4515383168392715,]", "",
     "cam_0: 'translation' is a required property"),
    ("[cam_0]", "[cam_0", "not valid TOML: Expected ']'"),
])
def test_malformed_caliscope_config_names_file_and_field(tmp_path, old, new, message):
    text = real("caliscope_4cam", "config.toml").read_text()
    assert old in text
    path = tmp_path / "config.toml"
    path.write_text(text.replace(old, new, 1))
    with pytest.raises(ValueError) as err:
        read_caliscope_toml(path)
    assert str(err.value).startswith(f"{path}: {message}")


@pytest.mark.parametrize("old, new, field", [
    ("rotation = [ 1.6882754799999993, 1.0483220499999997, -0.41955852000000016]", "rotation = [ 1.0, 2.0]",
     "cam_01/rotation"),
    ("size = [ 1088.0, 1920.0]", "size = [ 1088.5, 1920.0]", "cam_01: size: expected whole pixel counts"),
    ('name = "cam_02"', 'name = "cam_01"', "camera name 'cam_01' appears twice"),
])
def test_malformed_pose2sim_calibration_names_file_and_field(tmp_path, old, new, field):
    text = real("pose2sim_balancing", "Calib_qualisys.toml").read_text()
    assert old in text
    path = tmp_path / "Calib.toml"
    path.write_text(text.replace(old, new, 1))
    with pytest.raises(ValueError) as err:
        read_pose2sim_toml(path)
    assert "Calib.toml" in str(err.value) and field in str(err.value)


def test_unknown_files_are_refused_by_name(tmp_path):
    (tmp_path / "a.json").write_text('{"hello": 1}')
    (tmp_path / "b.txt").write_text("just text\n")
    (tmp_path / "c.toml").write_text("[table]\nkey = 1\n")
    for name, message in (("a.json", "neither a totalcapture calibration"), ("b.txt", "not a known calibration"),
                          ("c.toml", "rotation shapes none"), ("missing.toml", "cannot read")):
        with pytest.raises(ValueError, match=f"{name}.*{message}"):
            read_calibration(tmp_path / name)
    with pytest.raises(ValueError, match="format: expected one of"):
        read_calibration(tmp_path / "a.json", format="vicon")


def test_opencv_yaml_layout_checked_against_its_schema(tmp_path):
    """A node of the wrong kind (K_ as text) is named through data_schema/opencv_calibration."""
    import cv2
    fs = cv2.FileStorage(str(tmp_path / "intri.yml"), cv2.FILE_STORAGE_WRITE)
    fs.write("names", ["a"])
    fs.write("K_a", "not a matrix")
    fs.release()
    fs = cv2.FileStorage(str(tmp_path / "extri.yml"), cv2.FILE_STORAGE_WRITE)
    fs.write("T_a", np.zeros((3, 1)))
    fs.release()
    with pytest.raises(ValueError, match=r"intri\.yml: K_a: 'matrix' was expected"):
        read_calibration(tmp_path)

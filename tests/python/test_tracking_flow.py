"""Image input and optical flow of the tracker (totalcapture.tracking): the frame reader over
videos and image folders with its fault cases, and flow at points with its forward-backward check."""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from totalcapture.cameras.camera import Camera
from totalcapture.tracking.camera_frames import CameraFrames
from totalcapture.tracking.flow_image import FlowImage, texture_at
from totalcapture.tracking.frame_sources import find_frame_sources
from totalcapture.tracking.optical_flow import REASONS, flow_at, measure_flow
from totalcapture import OpticalFlowOptions

W, H = 64, 48
METHODS = ("lk", "dis", "rlof")


def camera(name: str, size=(W, H)) -> Camera:
    return Camera(name, K=[[50, 0, size[0] / 2], [0, 50, size[1] / 2], [0, 0, 1]], dist=[], R=np.eye(3),
                  t=[0, 0, 3], size=size)


def textured(h: int, w: int, seed: int, cell: int = 4) -> np.ndarray:
    """A float picture of blotches at several scales (std 40 grey levels around 128)."""
    rng = np.random.default_rng(seed)
    img = np.zeros((h, w))
    for s in (4 * cell, 2 * cell, cell):
        n = rng.normal(0, 1, (h // s + 3, w // s + 3))
        img += cv2.resize(n, ((w // s + 3) * s, (h // s + 3) * s), interpolation=cv2.INTER_CUBIC)[s:s + h, s:s + w] * s
    return (img - img.mean()) / img.std() * 40 + 128


def frames_of(count: int, seed: int, size=(W, H)) -> list[np.ndarray]:
    """`count` distinct BGR frames (frame k carries its number in its pixels too)."""
    out = []
    for k in range(count):
        base = textured(size[1], size[0], seed * 1000 + k, cell=2)
        bgr = np.stack([base, np.roll(base, 3, axis=1), np.roll(base, 5, axis=0)], axis=2)
        out.append(np.clip(bgr, 0, 255).astype(np.uint8))
    return out


def write_video(path: Path, frames: list[np.ndarray], fps: float = 30.0, fourcc: str = "FFV1") -> Path:
    h, w = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), fps, (w, h))
    assert writer.isOpened(), f"this OpenCV cannot write {fourcc}"
    for f in frames:
        writer.write(f)
    writer.release()
    return path


def write_folder(folder: Path, frames: list[np.ndarray]) -> Path:
    folder.mkdir(parents=True)
    for k, f in enumerate(frames):
        cv2.imwrite(str(folder / f"{k}.png"), f)   # unpadded names: natural order, not text order
    return folder


def read_all(frames: CameraFrames) -> list[dict[str, np.ndarray]]:
    return [dict(fs.grey) for fs in frames]


# ------------------------------------------------------------------ frame reader

def test_video_and_image_folder_read_identically_and_resume(tmp_path):
    pictures = frames_of(12, seed=1)
    (tmp_path / "v").mkdir()
    write_video(tmp_path / "v" / "cam01.avi", pictures)
    write_folder(tmp_path / "i" / "cam01", pictures)
    cams = [camera("cam_01")]
    with CameraFrames(cams, tmp_path / "v", frames=12) as fv, CameraFrames(cams, tmp_path / "i", frames=12) as fi:
        assert fv.report.warnings() == [] and fi.report.warnings() == []
        assert fv.report.views["cam_01"].kind == "video" and fi.report.views["cam_01"].kind == "images"
        video, folder = read_all(fv), read_all(fi)
    assert len(video) == len(folder) == 12
    for k in range(12):
        expected = cv2.cvtColor(pictures[k], cv2.COLOR_BGR2GRAY)
        assert np.array_equal(video[k]["cam_01"], expected), f"video frame {k}"
        assert np.array_equal(folder[k]["cam_01"], expected), f"folder frame {k}"
    for source in ("v", "i"):
        with CameraFrames(cams, tmp_path / source, frames=12, start=7) as resumed:
            assert resumed.position == 7
            again = read_all(resumed)
        assert len(again) == 5
        assert all(np.array_equal(a["cam_01"], b["cam_01"]) for a, b in zip(again, (video, folder)[source == "i"][7:]))
        with CameraFrames(cams, tmp_path / source, frames=12, colour=True) as back:
            for _ in range(9):
                back.read()
            back.seek(3)                      # backwards: decoded again from the start
            fs = back.read()
            assert fs.index == 3 and np.array_equal(fs.colour["cam_01"], pictures[3])


def test_frames_of_every_camera_come_together(tmp_path):
    (tmp_path / "v").mkdir()
    pics = {c: frames_of(6, seed=s) for s, c in enumerate(("cam01", "cam02"), 3)}
    for c, p in pics.items():
        write_video(tmp_path / "v" / f"{c}.avi", p)
    with CameraFrames([camera("cam_01"), camera("cam_02")], tmp_path / "v", frames=6) as fr:
        for fs in fr:
            for c, name in (("cam01", "cam_01"), ("cam02", "cam_02")):
                assert np.array_equal(fs.grey[name], cv2.cvtColor(pics[c][fs.index], cv2.COLOR_BGR2GRAY))


def fault_capture(tmp_path: Path) -> tuple[list[Camera], Path]:
    """cam01 good, cam02 shorter, cam03 wrong size, cam04 garbage, cam05 missing, cam06 other fps,
    cam07 a few pixels off (tolerated), cam08 rotated to portrait."""
    folder = tmp_path / "videos"
    folder.mkdir()
    write_video(folder / "cam01.avi", frames_of(8, 1))
    write_video(folder / "cam02.avi", frames_of(5, 2))
    write_video(folder / "cam03.avi", frames_of(8, 3, size=(96, 48)))
    (folder / "cam04.mp4").write_bytes(np.random.default_rng(0).integers(0, 256, 5000, dtype=np.uint8).tobytes())
    write_video(folder / "cam06.avi", frames_of(8, 6), fps=15)
    write_video(folder / "cam07.avi", frames_of(8, 7, size=(W + 8, H)))
    write_video(folder / "cam08.avi", frames_of(8, 8, size=(H, W)))
    return [camera(f"cam_0{i}") for i in range(1, 9)], folder


def test_each_fault_gets_its_documented_outcome_naming_file_and_camera(tmp_path):
    cams, folder = fault_capture(tmp_path)
    with CameraFrames(cams, folder, frames=8, rate=30.0) as fr:
        rep = fr.report
        codes = {c: [p.code for p in v.problems] for c, v in rep.views.items()}
        assert codes["cam_01"] == []
        assert codes["cam_02"] == ["short"]
        assert codes["cam_03"] == ["size"] and codes["cam_04"] == ["unreadable"] and codes["cam_05"] == ["missing"]
        assert codes["cam_06"] == ["frame_rate", "frame_rate"]      # against the detections and the others
        assert codes["cam_07"] == ["size_tolerated"] and codes["cam_08"] == ["size"]
        assert rep.used() == ["cam_01", "cam_02", "cam_06", "cam_07"]
        assert set(rep.left_out()) == {"cam_03", "cam_04", "cam_05", "cam_08"}
        for cam, view in rep.views.items():
            for p in view.problems:
                assert f"camera {cam}" in p.message
                if p.code != "missing":
                    assert Path(view.path).name in p.message
        assert "5 frames, the detections have 8" in rep.views["cam_02"].problems[0].message
        assert "96x48, the calibration says 64x48" in rep.views["cam_03"].problems[0].message
        assert "portrait against a landscape calibration" in rep.views["cam_08"].problems[0].message
        assert "15 fps" in rep.views["cam_06"].problems[0].message
        sets = read_all(fr)
    assert len(sets) == 8
    assert [sorted(s) for s in sets[:5]] == [["cam_01", "cam_02", "cam_06", "cam_07"]] * 5
    assert [sorted(s) for s in sets[5:]] == [["cam_01", "cam_06", "cam_07"]] * 3   # cam02's flow stops
    assert sets[0]["cam_07"].shape == (H, W + 8)
    d = rep.to_dict()
    assert d["left_out"].keys() == {"cam_03", "cam_04", "cam_05", "cam_08"} and len(d["views"]) == 8


def test_a_video_that_ends_before_its_container_says_stops_there(tmp_path):
    (tmp_path / "v").mkdir()
    path = write_video(tmp_path / "v" / "cam01.avi", frames_of(30, 4))
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])        # cut: the header still claims 30 frames
    with CameraFrames([camera("cam_01")], tmp_path / "v", frames=30) as fr:
        claimed = fr.report.views["cam_01"].frame_count
        sets = read_all(fr)
        view = fr.report.views["cam_01"]
    got = sum("cam_01" in s for s in sets)
    assert 0 < got < 30 and len(sets) == 30
    codes = [p.code for p in view.problems]
    if claimed == 30:
        assert codes == ["ended"] and view.ends_at == got
        assert "cam01.avi (camera cam_01): no frame" in view.problems[0].message
    else:                                              # the container knew: reported up front
        assert codes == ["short"] and view.ends_at == got


def test_an_unreadable_image_is_one_missing_frame(tmp_path):
    folder = write_folder(tmp_path / "i" / "cam01", frames_of(4, 5))
    (folder / "2.png").write_bytes(b"not a png")
    with CameraFrames([camera("cam_01")], tmp_path / "i", frames=4) as fr:
        sets = read_all(fr)
        problems = fr.report.views["cam_01"].problems
    assert ["cam_01" in s for s in sets] == [True, True, False, True]
    assert [p.code for p in problems] == ["bad_image"] and "2.png" in problems[0].message and problems[0].frame == 2


def test_bad_folders_are_errors_naming_them(tmp_path):
    with pytest.raises(ValueError, match="not a folder"):
        CameraFrames([camera("cam_01")], tmp_path / "nothing")
    (tmp_path / "v").mkdir()
    write_video(tmp_path / "v" / "stranger.avi", frames_of(2, 1))
    with pytest.raises(ValueError, match="stranger.*do not each match"):
        find_frame_sources(tmp_path / "v", ["cam_01"])


# ------------------------------------------------------------------ optical flow

def warp(img: np.ndarray, M: np.ndarray) -> np.ndarray:
    h, w = img.shape
    return cv2.warpAffine(img, M, (w, h), flags=cv2.INTER_CUBIC, borderMode=cv2.BORDER_REFLECT)


def grid(x0, y0, x1, y1, step) -> np.ndarray:
    xs, ys = np.meshgrid(np.arange(x0, x1, step), np.arange(y0, y1, step))
    return np.stack([xs.ravel(), ys.ravel()], axis=1).astype(np.float64) + 0.37   # off the pixel centres


@pytest.mark.parametrize("method", METHODS)
def test_a_known_shift_and_rotation_is_recovered_to_subpixel(method):
    img = textured(160, 200, seed=11, cell=2)
    M = cv2.getRotationMatrix2D((100, 80), 3.0, 1.0)
    M[:, 2] += (2.6, -1.3)
    a, b = np.clip(img, 0, 255).astype(np.uint8), np.clip(warp(img, M), 0, 255).astype(np.uint8)
    pts = grid(30, 30, 170, 130, 6)
    true = pts @ M[:, :2].T + M[:, 2]
    targets, ok = flow_at(a, b, pts, method=method)
    assert ok.mean() > 0.9
    err = np.linalg.norm(targets[ok] - true[ok], axis=1)
    assert np.median(err) < 0.15 and np.percentile(err, 95) < 0.4, (np.median(err), np.percentile(err, 95))
    assert np.isnan(targets[~ok]).all()


@pytest.mark.parametrize("method", METHODS)
def test_the_forward_backward_check_drops_points_an_occluder_covers(method):
    """Background drifts by (1.5, 0.5) px; a block of finer print moves 30 px right over it.
    Points the block covers in the second frame have nothing to flow to and must go: with no
    match, the flow stays near the start both ways, so the round trip alone passes many of them;
    the patch at the target then shows the block (mismatch). The covered points are half a
    window from the block's edges (near an edge the flow can follow the edge both ways: the
    tracker's visibility test keeps vertices off such rims)."""
    bg = textured(150, 220, seed=21, cell=2)
    block = textured(60, 60, seed=22, cell=1)[::-1]
    M = np.float32([[1, 0, 1.5], [0, 1, 0.5]])

    def frame(background, x):
        out = background.copy()
        out[45:105, x:x + 60] = block
        return np.clip(out, 0, 255).astype(np.uint8)

    a, b = frame(bg, 50), frame(warp(bg, M), 80)
    pts = grid(8, 8, 212, 142, 2)
    x, y = pts[:, 0], pts[:, 1]
    covered = (x >= 121) & (x <= 127) & (y >= 56) & (y <= 94)               # bg in a, block in b
    far = (x < 50 - 12) | (x > 140 + 12) | (y < 45 - 12) | (y > 105 + 12)
    assert covered.sum() >= 50
    r = measure_flow(a, b, pts, OpticalFlowOptions(method=method))
    assert r.ok[covered].mean() <= 0.05, r.ok[covered].mean()
    assert r.ok[far].mean() >= 0.95
    assert set(r.reason[covered & ~r.ok]) <= {REASONS.index(k) for k in ("forward_backward", "lost", "mismatch")}
    err = np.linalg.norm(r.targets[far & r.ok] - (pts[far & r.ok] + [1.5, 0.5]), axis=1)
    assert np.median(err) < 0.15


@pytest.mark.parametrize("method", METHODS)
def test_flat_areas_and_points_outside_are_dropped(method):
    img = textured(120, 160, seed=31, cell=2)
    img[20:100, 90:150] = 128.0                                # flat
    img[20:100, 10:40] = 60.0
    img[20:100, 40:70] = 190.0                                 # a straight edge at x = 40
    a = np.clip(img, 0, 255).astype(np.uint8)
    b = np.clip(warp(img, np.float32([[1, 0, 1.0], [0, 1, 0.5]])), 0, 255).astype(np.uint8)
    flat = grid(100, 30, 140, 90, 4)
    edge = np.stack([np.full(10, 40.0), np.linspace(30, 90, 10)], axis=1)
    outside = np.array([[-3.0, 10], [10, 200], [np.nan, 5], [159.5, 10]])
    r = measure_flow(a, b, np.vstack([flat, edge, outside]), OpticalFlowOptions(method=method))
    n, m = len(flat), len(edge)
    assert (r.reason[:n + m] == REASONS.index("textureless")).all()
    assert (r.reason[n + m:] == REASONS.index("outside")).all() and not r.ok.any()
    assert np.all(r.texture[:n] < 0.1) and np.all(r.texture[n:n + m] < 1.0)


def test_texture_is_the_weaker_gradient_in_grey_levels_per_pixel():
    """A ramp (one gradient direction) has none; A (sin kx + sin ky) over whole periods has
    mean gradient products diag(A^2 sin^2(k) / 2) with central differences: sqrt of that."""
    y, x = np.mgrid[0:68, 0:68].astype(float)
    pts = np.array([[34.0, 34.0], [20.0, 40.0]])
    ramp = np.clip(3 * x + 20, 0, 255).astype(np.uint8)
    assert np.all(texture_at(ramp, pts, 9) < 0.05)
    k = 2 * np.pi / 17
    waves = np.round(128 + 40 * np.sin(k * x) + 40 * np.sin(k * y)).astype(np.uint8)
    assert texture_at(waves, pts, 17) == pytest.approx(40 * np.sin(k) / np.sqrt(2), rel=0.03)


def test_a_picture_is_prepared_once_and_serves_two_pairs():
    pics = [np.clip(textured(120, 160, seed=41, cell=2), 0, 255).astype(np.uint8)]
    for k in (1, 2):
        pics.append(np.clip(warp(pics[0].astype(float), np.float32([[1, 0, 1.2 * k], [0, 1, 0]])), 0, 255).astype(np.uint8))
    images = [FlowImage(p) for p in pics]
    pts = grid(30, 30, 130, 90, 8)
    opts = OpticalFlowOptions(method="dis", downscale=2.0)
    t1, ok1 = flow_at(images[0], images[1], pts, options=opts)
    shrunk = images[1].shrunk(2.0)
    t2, ok2 = flow_at(images[1], images[2], t1[ok1], options=opts)
    assert images[1].shrunk(2.0) is shrunk                      # not rebuilt for the second pair
    assert ok1.mean() > 0.9 and ok2.mean() > 0.9
    err = np.linalg.norm(t2[ok2] - (pts[ok1][ok2] + [2.4, 0]), axis=1)
    assert np.median(err) < 0.3
    same, _ = flow_at(pics[0], pics[1], pts, options=opts)     # arrays work the same as FlowImages
    assert np.allclose(same, t1, equal_nan=True)
    colour = cv2.cvtColor(pics[0], cv2.COLOR_GRAY2BGR)
    assert np.array_equal(FlowImage(colour).grey, pics[0])


def test_bad_options_and_arguments_are_named():
    with pytest.raises(ValueError, match="OpticalFlowOptions.method"):
        OpticalFlowOptions(method="farneback")
    with pytest.raises(ValueError, match="OpticalFlowOptions.lk_window_px"):
        OpticalFlowOptions(lk_window_px=20)
    with pytest.raises(ValueError, match="OpticalFlowOptions.downscale"):
        OpticalFlowOptions(downscale=0.5)
    a = np.zeros((20, 30), np.uint8)
    with pytest.raises(ValueError, match="points"):
        flow_at(a, a, np.zeros((3, 3)))
    with pytest.raises(ValueError, match="different sizes"):
        flow_at(a, np.zeros((21, 30), np.uint8), np.zeros((1, 2)))
    with pytest.raises(ValueError, match="image"):
        FlowImage(np.zeros((20, 30), np.float32))
    t, ok = flow_at(a, a, np.zeros((0, 2)))
    assert t.shape == (0, 2) and ok.shape == (0,)

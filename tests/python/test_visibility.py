"""The core's z-buffer and vertex visibility (_core.depth_buffer, _core.visible_vertices) against
the studio's Embree ray caster, on the real Frank model fitted to Pose2Sim's triangulation of the
pose2sim_balancing capture, seen by its 1088x1920 cameras; and the binding's refusals."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from totalcapture import _core
from totalcapture.cameras.camera import Camera
from totalcapture.cameras.pinhole import pinhole_dict
from totalcapture.evaluation.visibility_check import agreement, ray_cast_truth
from totalcapture.studio.render import RayCaster
from totalcapture.studio.scene import SceneMesh

P2S = Path(__file__).parents[2].parent / "shared/data/real/pose2sim_balancing"
needs_p2s = pytest.mark.skipif(not P2S.is_dir(), reason=f"real data not here: {P2S} (CI has ../shared/data/real)")

# Per downscale: least precision (any occluder), precision counting surfaces in contact (within
# 1 cm) as seen, recall outside the rim band. Measured (bench/bench_visibility.py, 12 views):
# 1/1 0.990 / 0.998 / 0.990, 1/2 0.987 / 0.997 / 0.984, 1/4 0.983 / 0.994 / 0.978 on average.
FLOORS = {1: (0.98, 0.995, 0.98), 2: (0.975, 0.99, 0.97), 4: (0.965, 0.985, 0.955)}


@pytest.fixture(scope="module")
def posed(frank):
    """(vertices, faces, cameras): frame 50 of the capture fitted, its cameras' pinhole parts."""
    from totalcapture import fit_frame
    from totalcapture.io.calibration import read_calibration
    from totalcapture.io.trc_file import pose2sim_trc_keypoints, read_trc
    trc = pose2sim_trc_keypoints(read_trc(next((P2S / "pose-3d").glob("*.trc"))))
    vertices = fit_frame(frank, {"body25b": trc[50][0]["body25b"]}).vertices
    cameras = [Camera(c.name, c.K, np.zeros(0), c.R, c.t, c.size)
               for c in read_calibration(P2S / "Calib_qualisys.toml")]
    return vertices, frank.faces.astype(np.int32), cameras


def grid_camera(camera: Camera, s: int) -> Camera:
    """The camera of the 1/s grid: its pixel (i, j) is the block of full pixels the core's grid pixel covers."""
    k = camera.K.copy()
    k[0, :2] /= s
    k[1, 1] /= s
    k[:2, 2] = (k[:2, 2] + 0.5) / s - 0.5
    w, h = camera.size
    return Camera(camera.name, k, np.zeros(0), camera.R, camera.t, (-(-w // s), -(-h // s)))


@needs_p2s
@pytest.mark.parametrize("s", [1, 2])
def test_depth_buffer_is_the_ray_cast_depth(posed, s):
    vertices, faces, cameras = posed
    caster = RayCaster([SceneMesh("frank", vertices, faces, np.ones(len(faces), np.int32),
                                  np.full((len(faces), 3), 200, np.uint8))])
    for camera in cameras[:2]:
        ours = _core.depth_buffer(vertices, faces, camera=pinhole_dict(camera), downscale=s)
        truth = caster.render(grid_camera(camera, s))
        assert ours["depth"].shape == truth.depth.shape
        hit, true_hit = ours["triangle"] >= 0, truth.face >= 0
        assert true_hit.sum() > 20000 / s ** 2
        # Both sample the pixel centres: only centres within float error of the outline differ.
        assert (hit != true_hit).sum() <= 1e-3 * true_hit.sum()
        both = hit & true_hit
        error = np.abs(ours["depth"][both] - truth.depth[both])
        assert np.quantile(error, 0.999) < 1e-4 and np.median(error) < 1e-5
        assert np.isinf(ours["depth"][~hit]).all()
        # The same triangle wherever neither sits on a shared edge.
        assert (ours["triangle"][both] == truth.face[both]).mean() > 0.995


@needs_p2s
@pytest.mark.parametrize("s", [1, 2, 4])
def test_visible_vertices_agree_with_ray_casting(posed, s):
    vertices, faces, cameras = posed
    for camera in cameras:
        truth = ray_cast_truth(vertices, faces, camera)
        out = _core.visible_vertices(vertices, faces, camera=pinhole_dict(camera), downscale=s)
        a = agreement(out["ids"], truth, band_px=3.0 + 1.25 * s + 1)
        precision, contact, recall = FLOORS[s]
        assert a["precision"] >= precision, (camera.name, a)
        assert a["precision_contact"] >= contact, (camera.name, a)
        assert a["recall"] >= recall, (camera.name, a)
        assert a["core"] > 1000 and a["seen"] > 0.4 * a["visible"], (camera.name, a)


@needs_p2s
def test_outputs_line_up(posed):
    vertices, faces, cameras = posed
    camera = cameras[0]
    out = _core.visible_vertices(vertices, faces, camera=pinhole_dict(camera))
    ids = out["ids"]
    assert ids.dtype == np.int32 and np.all(np.diff(ids) > 0)
    assert out["pixels"].shape == (len(ids), 2) and out["depths"].shape == (len(ids),)
    x = camera.to_camera(vertices[ids])
    uv = x @ camera.K.T
    np.testing.assert_allclose(out["pixels"], uv[:, :2] / uv[:, 2:], atol=1e-9)
    np.testing.assert_allclose(out["depths"], x[:, 2], atol=1e-12)
    sight = out["sight"]
    assert sight.shape == (len(vertices),) and sight.dtype == np.uint8
    assert np.array_equal(np.flatnonzero(sight == _core.VERTEX_SIGHTS.index("seen")), ids)
    # Given normals are used: the model's own (area-weighted) give the same set, all turned away none.
    from totalcapture.evaluation.visibility_check import vertex_normals
    n = vertex_normals(vertices, faces)
    assert np.array_equal(_core.visible_vertices(vertices, faces, camera=pinhole_dict(camera), normals=n)["ids"], ids)
    away = vertices - camera.centre
    assert len(_core.visible_vertices(vertices, faces, camera=pinhole_dict(camera), normals=away)["ids"]) == 0


def test_bad_input_is_refused_naming_the_argument():
    v = np.array([[0, 0, 2], [0.1, 0, 2], [0, 0.1, 2]], dtype=float)
    f = np.array([[0, 2, 1]], dtype=np.int32)
    cam = {"R": np.eye(3), "t": np.zeros(3), "fx": 500.0, "fy": 500.0, "cx": 320.0, "cy": 240.0, "width": 640,
           "height": 480}
    assert len(_core.visible_vertices(v, f, camera=cam, rim_px=0)["ids"]) == 3

    def refused(error, match, vertices=v, faces=f, camera=cam, **kw):
        with pytest.raises(error, match=match):
            _core.visible_vertices(vertices, faces, camera=camera, **kw)

    refused(ValueError, "^vertices", vertices=v[:, :2])
    refused(ValueError, "^vertices", vertices=np.where(v == 0.1, np.nan, v))
    refused(ValueError, "^faces", faces=f[:, :2])
    refused(ValueError, "^faces", faces=np.array([[0, 1, 3]]))
    refused(ValueError, "^faces", faces=np.array([[0, -1, 2]]))
    refused(ValueError, "^faces", faces=np.array([[0.0, 1.0, 2.0]]))
    refused(ValueError, "^normals", normals=np.zeros((2, 3)))
    refused(ValueError, "^normals", normals=np.full((3, 3), np.inf))
    refused(ValueError, "^camera: missing key 'fy'", camera={k: x for k, x in cam.items() if k != "fy"})
    refused(ValueError, "^camera: unknown key 'k1'", camera={**cam, "k1": 0.1})
    refused(ValueError, "^camera.R", camera={**cam, "R": np.eye(2)})
    refused(ValueError, "^camera: rotation", camera={**cam, "R": 2 * np.eye(3)})
    refused(ValueError, "^camera: focal", camera={**cam, "fx": -1.0})
    refused(ValueError, "^camera: width", camera={**cam, "width": 0})
    refused(TypeError, "unknown option 'rim'", rim=2)
    refused(ValueError, "^downscale", downscale=0)
    refused(ValueError, "^rim_px", rim_px=-1.0)
    refused(ValueError, "^min_facing_cos", min_facing_cos=1.5)
    refused(TypeError, "^VisibilityOptions.depth_jump_m", depth_jump_m="far")
    with pytest.raises(ValueError, match="^downscale"):
        _core.depth_buffer(v, f, camera=cam, downscale=0)
    with pytest.raises(ValueError, match="^near_m"):
        _core.depth_buffer(v, f, camera=cam, near_m=0.0)

"""Evaluation: exact surface distances, silhouette IoU with the studio's ray caster, the
three-colour overlap picture, and a tiny run of the silhouette benchmark."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import cv2
import numpy as np
import pytest
import trimesh

from totalcapture.evaluation import (MeshDistance, OverlapStats, SilhouetteOverlap, SilhouetteRenderer,
                                     overlap_sheet, overlaps, point_triangle_distance, write_png)
from totalcapture.evaluation.surface_distance import surface_distance
from totalcapture.evaluation.overlap_picture import BOTH_RGB, FIT_ONLY_RGB, GT_ONLY_RGB, overlap_picture
from totalcapture.studio import Label, SceneMesh, look_at
from totalcapture.studio.rig import intrinsics

BENCH = Path(__file__).resolve().parents[2] / "bench" / "bench_silhouettes.py"


def grid(n: int = 20, size: float = 1.0, z: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """A flat square in the plane z, n x n cells of two triangles."""
    g = np.linspace(-size / 2, size / 2, n + 1)
    xx, yy = np.meshgrid(g, g, indexing="ij")
    v = np.stack([xx.ravel(), yy.ravel(), np.full(xx.size, z)], axis=1)
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    a = (i * (n + 1) + j).ravel()
    f = np.concatenate([np.stack([a, a + n + 1, a + n + 2], 1), np.stack([a, a + n + 2, a + 1], 1)])
    return v, f


def brute_force(points: np.ndarray, v: np.ndarray, f: np.ndarray) -> np.ndarray:
    tri = v[f]
    return np.array([point_triangle_distance(np.repeat(p[None], len(f), 0), tri[:, 0], tri[:, 1], tri[:, 2]).min()
                     for p in points])


# ---- point-to-triangle and mesh distances ---------------------------------------------------

def test_point_triangle_distance_in_every_region():
    a, b, c = np.array([0.0, 0, 0]), np.array([1.0, 0, 0]), np.array([0.0, 1, 0])
    cases = {(0.2, 0.2, 0.5): 0.5,                      # above the face
             (-1.0, -1.0, 0.0): np.sqrt(2),             # beyond vertex a
             (2.0, 0.0, 1.0): np.sqrt(2),               # beyond vertex b
             (0.0, 3.0, 0.0): 2.0,                      # beyond vertex c
             (0.5, -0.3, 0.4): 0.5,                     # beside edge ab
             (-0.3, 0.5, 0.0): 0.3,                     # beside edge ac
             (1.0, 1.0, 0.0): np.sqrt(0.5)}             # beside edge bc
    p = np.array(list(cases))
    n = len(p)
    got = point_triangle_distance(p, np.tile(a, (n, 1)), np.tile(b, (n, 1)), np.tile(c, (n, 1)))
    np.testing.assert_allclose(got, list(cases.values()), atol=1e-12)
    # A triangle squashed onto a segment still gives the distance to that segment.
    flat = point_triangle_distance(np.array([[0.5, 1.0, 0.0]]), a[None], b[None], (a + b)[None] / 2)
    np.testing.assert_allclose(flat, [1.0], atol=1e-12)


def test_mesh_distance_is_exact_against_brute_force():
    rng = np.random.default_rng(3)
    ball = trimesh.creation.icosphere(subdivisions=2)
    v = np.asarray(ball.vertices) * [0.6, 1.0, 1.4]
    f = np.asarray(ball.faces)
    # A few huge triangles next to the small ones: the buckets must still find them.
    v = np.concatenate([v, [[3.0, -2, -2], [3.0, 2, -2], [3.0, 0, 2]]])
    f = np.concatenate([f, [[len(v) - 3, len(v) - 2, len(v) - 1]]])
    p = rng.normal(size=(400, 3)) * 1.5
    np.testing.assert_allclose(MeshDistance(v, f).distances(p), brute_force(p, v, f), atol=1e-12)


def test_identical_surface_has_zero_distance_and_shifted_plane_the_shift():
    v, f = grid()
    same = surface_distance(v, f, v, f)
    assert same.mean == 0.0 and same.max == 0.0
    for d in (0.003, 0.02, 0.1):
        s = surface_distance(v + [0, 0, d], f, v, f)
        assert s.mean == pytest.approx(d, abs=1e-12)
        assert s.quantile(0.5) == pytest.approx(d, abs=1e-12)


def test_shell_grown_by_d_is_d_away_and_weights_follow_area():
    ball = trimesh.creation.icosphere(subdivisions=4)
    v, f = np.asarray(ball.vertices), np.asarray(ball.faces)
    for d in (0.01, 0.05):
        s = surface_distance(v * (1 + d), f, v, f)
        # Facets of the unit icosphere lie up to ~1.3 mm inside the sphere through the vertices.
        assert abs(s.mean - d) < 2e-3
    # Dense sampling in one corner must not pull the mean: half the plane at 1 cm, half at 3 cm,
    # with the far half meshed 4x finer.
    near_v, near_f = grid(5, 1.0)
    far_v, far_f = grid(20, 1.0)
    src_v = np.concatenate([near_v * [1, 0.5, 1] + [0, -0.25, 0.01], far_v * [1, 0.5, 1] + [0, 0.25, 0.03]])
    src_f = np.concatenate([near_f, far_f + len(near_v)])
    dst_v, dst_f = grid(10, 2.0)
    assert surface_distance(src_v, src_f, dst_v, dst_f).mean == pytest.approx(0.02, abs=1e-12)


def test_mesh_distance_refuses_bad_faces():
    v, f = grid(2)
    with pytest.raises(ValueError, match="outside"):
        MeshDistance(v, f + 100)
    with pytest.raises(ValueError, match="non-empty"):
        MeshDistance(v, np.zeros((0, 3), int))


# ---- silhouettes ----------------------------------------------------------------------------

def front_camera(size=(320, 240), focal=400.0):
    """A camera 2 m in front of the plane y = 0 (looking along +Y)."""
    return look_at("c", (0.0, -2.0, 1.0), (0.0, 0.0, 1.0), intrinsics(size, focal), size)


def square(side: float, x: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """A square facing the camera in the plane y = 0, centred at (x, 0, 1)."""
    v, f = grid(4, side)
    return v[:, [0, 2, 1]] + [x, 0.0, 1.0], f


def test_same_mesh_overlaps_fully():
    cam = front_camera()
    v, f = square(0.6)
    renderer = SilhouetteRenderer([cam])
    a, b = renderer.render(v, f)[0], renderer.render(v.copy(), f)[0]
    o = SilhouetteOverlap.of(a, b)
    assert o.gt > 1000 and o.iou == 1.0 and o.recall == 1.0 and o.precision == 1.0


@pytest.mark.parametrize("shift", [0.05, 0.15, 0.3])
def test_sideways_shift_drops_iou_as_the_areas_say(shift):
    """A square of side s parallel to the image, shifted sideways by d: IoU = (s - d) / (s + d)."""
    cam = front_camera()
    s = 0.6
    renderer = SilhouetteRenderer([cam])
    gt = renderer.render(*square(s))[0]
    fit = renderer.render(*square(s, shift))[0]
    o = overlaps([gt], [fit])[0]
    expected = (s - shift) / (s + shift)
    assert o.iou == pytest.approx(expected, abs=0.01)
    assert o.recall == pytest.approx(1 - shift / s, abs=0.01) and o.precision == pytest.approx(o.recall, abs=1e-3)


def test_occluders_hide_the_same_pixels_of_both():
    cam = front_camera()
    # A board in front of the lower half of the square (between it and the camera).
    board_v = np.array([[-1.0, -0.5, 0.0], [1.0, -0.5, 0.0], [1.0, -0.5, 1.0], [-1.0, -0.5, 1.0]])
    board = SceneMesh("board", board_v, [[0, 1, 2], [0, 2, 3]], Label.CLUTTER, (9, 9, 9))
    free = SilhouetteRenderer([cam]).render(*square(0.6))[0]
    hidden = SilhouetteRenderer([cam], [board]).render(*square(0.6))[0]
    assert 0.3 < hidden.sum() / free.sum() < 0.7 and not (hidden & ~free).any()
    with pytest.raises(ValueError, match="person labels"):
        SilhouetteRenderer([cam], [SceneMesh("p", board_v, [[0, 1, 2]], Label.SKIN, (1, 1, 1))])


def test_overlap_stats_skip_empty_images():
    full, empty = np.ones((4, 4), bool), np.zeros((4, 4), bool)
    half = full.copy()
    half[:, 2:] = False
    frames = [overlaps([full, empty], [half, empty]), overlaps([full, full], [full, half])]
    stats = OverlapStats.of(frames)
    assert np.isnan(stats.iou[0, 1])
    s = stats.summary()
    assert s["images"] == 3
    assert s["iou_mean"] == pytest.approx(100 * (0.5 + 1 + 0.5) / 3)
    assert s["iou_frame_mean"] == pytest.approx(100 * (0.5 + 0.75) / 2)
    np.testing.assert_allclose(stats.per_camera(), [0.75, 0.5])
    with pytest.raises(ValueError, match="shapes differ"):
        SilhouetteOverlap.of(full, np.ones((3, 4), bool))


# ---- the picture ----------------------------------------------------------------------------

def test_overlap_picture_colours(tmp_path):
    gt = np.zeros((20, 30), bool)
    fit = np.zeros((20, 30), bool)
    gt[5:15, 5:15] = True
    fit[5:15, 10:20] = True
    bg = np.full((20, 30, 3), 200, np.uint8)
    pic = overlap_picture(gt, fit, bg, dim=0.5)
    assert tuple(pic[10, 6]) == GT_ONLY_RGB
    assert tuple(pic[10, 17]) == FIT_ONLY_RGB
    assert tuple(pic[10, 12]) == BOTH_RGB
    assert tuple(pic[1, 1]) == (100, 100, 100)                       # dimmed background
    counts = {c: int((pic == c).all(axis=2).sum()) for c in (GT_ONLY_RGB, FIT_ONLY_RGB, BOTH_RGB)}
    assert counts == {GT_ONLY_RGB: 50, FIT_ONLY_RGB: 50, BOTH_RGB: 50}
    sheet = overlap_sheet([[pic, pic]], [["a", "b"]], ["row"])
    path = tmp_path / "o.png"
    write_png(path, sheet)
    back = cv2.imread(str(path))[..., ::-1]
    assert back.shape == sheet.shape and (back == BOTH_RGB).all(axis=2).sum() == 100
    with pytest.raises(ValueError):
        overlap_picture(gt, fit[:10])


# ---- the benchmark, end to end (needs the MakeHuman assets) ----------------------------------

@pytest.fixture(scope="module")
def bench():
    from totalcapture.evaluation import studio_comparison
    return studio_comparison


def test_bench_script_runs_the_package_comparison():
    """bench/bench_silhouettes.py is the command line of evaluation.studio_comparison."""
    spec = importlib.util.spec_from_file_location("bench_silhouettes", BENCH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    from totalcapture.evaluation import studio_comparison
    assert mod.run_bench is studio_comparison.run_bench


@pytest.fixture(scope="module")
def model_ctx(frank, ctx):
    return frank, ctx


def test_noisy_keypoints_are_seeded_and_follow_the_groups(bench):
    class Person:
        keypoints = {"body25": np.zeros((25, 3)), "face70": np.zeros((70, 3))}
    sigma = {"body": 0.01, "hands": 0.005, "face": 0.002}
    a = bench.noisy_keypoints(Person, ["body25", "face70"], np.random.default_rng(1), sigma, 0.0)
    b = bench.noisy_keypoints(Person, ["body25", "face70"], np.random.default_rng(1), sigma, 0.0)
    np.testing.assert_array_equal(a["face70"], b["face70"])
    assert a["body25"].shape == (25, 4) and ((a["body25"][:, 3] >= 0.6) & (a["body25"][:, 3] <= 1)).all()
    assert 0.006 < a["body25"][:, :3].std() < 0.014 and 0.0015 < a["face70"][:, :3].std() < 0.0025
    gone = bench.noisy_keypoints(Person, ["face70"], np.random.default_rng(1), sigma, 0.5)["face70"]
    assert 15 < np.isnan(gone[:, 0]).sum() < 55 and np.isnan(gone[np.isnan(gone[:, 0])]).all()


def test_rendered_ground_truth_matches_the_captured_silhouettes(model_ctx):
    """The renderer of the fitted mesh is the capture's: the person's own mesh scores IoU 1,
    the person's model mesh (no clothes, off-basis skin) less."""
    from totalcapture.studio import CaptureOptions, Studio
    from totalcapture.studio.ground_truth import make_person
    model, ctx = model_ctx
    person = make_person(model, ctx, 2)
    studio = Studio.default(n_colour=4, n_depth=1, depth_scale=0.2)
    cap = studio.capture(person, 2, CaptureOptions(colour_scale=0.1, colour_images=False, depth_colour=False))
    renderer = SilhouetteRenderer.for_capture(studio, cap)
    visible = person.scene_mesh()
    assert [o.iou for o in overlaps(cap.silhouettes, renderer.render(visible.vertices, visible.faces))] == [1.0] * 4
    model_iou = [o.iou for o in overlaps(cap.silhouettes, renderer.render(person.model_vertices, model.faces))]
    assert all(0.5 < x < 0.99 for x in model_iou)


def test_bench_runs_two_frames(bench, model_ctx, tmp_path):
    model, ctx = model_ctx
    cfg = bench.quick_config(frames=2, seed=7)
    report = bench.run_bench(cfg, model, ctx, log=lambda s: None)
    rows = report["rows"]
    assert set(rows) == {"body_only", "frank", "frank_icp"}
    assert rows["frank_icp"]["available"] == bench.icp_available()
    for r in ("body_only", "frank"):
        e = rows[r]
        assert e["frames"] == 2 and not e["failed"]
        assert 40.0 < e["iou_mean"] < 99.0 and e["images"] == 2 * cfg.n_colour
        assert 0.0 < e["skin_mm_mean"] < 60.0 and e["clothed_mm_mean"] > e["skin_mm_mean"] * 0.5
        assert len(e["per_frame"]["iou"]) == 2 and len(e["per_camera_iou"]) == cfg.n_colour
    bench.write_outputs(report, tmp_path, "test")
    md = (tmp_path / "silhouettes.md").read_text()
    assert "(ii) Frank, keypoints" in md and "IoU = |G ∩ F| / |G ∪ F|" in md
    if not bench.icp_available():
        assert "not available yet" in md
    pic = cv2.imread(str(tmp_path / "overlap.png"))[..., ::-1]
    for colour in (GT_ONLY_RGB, FIT_ONLY_RGB, BOTH_RGB):
        assert (pic == colour).all(axis=2).sum() > 20

"""The synthetic studio: ray-cast depth, sensor noise, silhouettes, labelled clouds, the rig,
the ground-truth person and the studio file."""
from __future__ import annotations

import json
import time

import cv2
import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from totalcapture.io.studio_file import read_studio, write_studio
from totalcapture.pointcloud import backproject_depth
from totalcapture.studio import (CaptureOptions, DepthNoise, DomeOptions, Label, SceneMesh, SceneOptions, Studio,
                                 dome_rig, is_person, look_at)
from totalcapture.studio.render import CameraRays, RayCaster
from totalcapture.studio.rig import intrinsics
from totalcapture.studio.scene import static_scene
from totalcapture.studio.sensor_noise import apply_depth_noise

DEPTH_K = intrinsics((640, 576), 504.0)


def wall(y: float = 0.0, half: float = 10.0) -> SceneMesh:
    """A vertical square in the plane y = const, facing -Y."""
    v = np.array([[-half, y, -half], [half, y, -half], [half, y, half], [-half, y, half]])
    return SceneMesh("wall", v, [[0, 1, 2], [0, 2, 3]], Label.CLUTTER, (200, 200, 200))


def depth_camera(distance: float, size=(640, 576), dist=()) -> object:
    """A Kinect-like camera `distance` in front of the plane y = 0, looking along +Y."""
    return look_at("k", (0.0, -distance, 1.0), (0.0, 0.0, 1.0), intrinsics(size, 504.0 * size[0] / 640), size, dist)


# ---- depth of known geometry --------------------------------------------------------------

def test_depth_of_a_plane_is_its_distance():
    cam = depth_camera(2.0)
    view = RayCaster([wall()]).render(cam)
    assert view.hit.all()
    np.testing.assert_allclose(view.depth, 2.0, atol=2e-6)
    # Incidence: cos = 1 on the axis, the corner rays hit at the lens' half-diagonal angle.
    assert abs(view.cos_incidence[288, 320] - 1.0) < 1e-5          # float32 rays
    corner = np.arctan(np.hypot(319.5, 287.5) / 504.0)
    assert abs(view.cos_incidence[0, 0] - np.cos(corner)) < 1e-4


@pytest.mark.parametrize("dist", [(), (-0.2, 0.05, 0.0, 0.0, 0.0)])
def test_depth_of_a_sphere_matches_ray_sphere_intersection(dist):
    cam = depth_camera(2.0, size=(160, 144), dist=dist)
    centre, r = np.array([0.1, 0.0, 1.05]), 0.4
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=r)
    mesh = SceneMesh("ball", np.asarray(sphere.vertices) + centre, np.asarray(sphere.faces), Label.CLUTTER, (1, 2, 3))
    rays = CameraRays.of(cam)
    view = RayCaster([mesh]).render(cam, rays)
    d = rays.directions.astype(np.float64)
    oc = cam.centre - centre
    b = d @ oc
    a = np.einsum("ij,ij->i", d, d)
    disc = b * b - a * (oc @ oc - r * r)
    hit = disc > 0
    s = (-b - np.sqrt(np.where(hit, disc, 0))) / a              # depth, since d has camera z = 1
    facing = hit & (view.cos_incidence.ravel() > 0.3)
    assert facing.sum() > 1000
    np.testing.assert_allclose(view.depth.ravel()[facing], s[facing], atol=5e-4)
    assert abs(view.depth.max() - 0) > 0 and view.depth[view.hit].min() == pytest.approx(2.0 - r, abs=2e-3)
    # Back-projection of the rendered depth lands on the sphere.
    cloud = backproject_depth(view.depth, cam)
    radius = np.linalg.norm(cloud.points - centre, axis=1)
    assert np.abs(radius - r).max() < 1.5e-3        # facets of the icosphere, not the maths


# ---- sensor noise -------------------------------------------------------------------------

@pytest.mark.parametrize("distance,sigma_mm", [(2.0, 3.0), (3.0, 6.75)])
def test_noise_std_grows_with_depth_squared(distance, sigma_mm):
    cam = depth_camera(distance)
    view = RayCaster([wall()]).render(cam)
    noise = DepthNoise(max_depth_m=10.0)
    z, lab = apply_depth_noise(view.depth, view.cos_incidence, view.labels, noise, np.random.default_rng(5))
    ok = z > 0
    err = (z[ok] - distance) * 1e3
    assert ok.mean() > 0.95                         # dropouts and blobs are a few per cent at most
    assert abs(err.std() - sigma_mm) < 0.05 * sigma_mm
    assert abs(err.mean()) < 0.05
    assert (lab[~ok] == Label.NONE).all() and not (lab == Label.FLYING).any()   # a plane has no edges


def test_flying_pixels_holes_and_range():
    cam = depth_camera(2.0, size=(320, 288))
    box = trimesh.creation.box(extents=(0.6, 0.2, 0.6))
    front = SceneMesh("box", np.asarray(box.vertices) + [0, -0.8, 1.0], np.asarray(box.faces), Label.CLUTTER, (9, 9, 9))
    view = RayCaster([wall(), front]).render(cam)
    rng = np.random.default_rng(0)
    z, lab = apply_depth_noise(view.depth, view.cos_incidence, view.labels,
                               DepthNoise(sigma_ref_m=0.0, dropout=0.0, hole_blobs=0, flying_fraction=0.5), rng)
    fly = lab == Label.FLYING
    assert 20 < fly.sum() < 2000
    box_front = 2.0 - 0.8 - 0.1
    assert (z[fly] > box_front).all() and (z[fly] < 2.0).all()     # in between the two surfaces
    assert np.isclose(z[~fly & (z > 0)], view.depth[~fly & (z > 0)]).all()
    z, lab = apply_depth_noise(view.depth, view.cos_incidence, view.labels, DepthNoise.none(max_depth_m=1.5), rng)
    assert (z[view.depth > 1.5] == 0).all() and (lab[view.depth > 1.5] == Label.NONE).all()
    assert (z[view.depth <= 1.5] == view.depth[view.depth <= 1.5]).all()


# ---- the default rig ------------------------------------------------------------------------

def test_default_rig_is_a_dome_of_cameras_looking_at_the_middle():
    rig = dome_rig()
    assert len(rig.colour) == 30 and len(rig.depth) == 10
    assert {c.size for c in rig.colour} == {(1920, 1080)} and {c.size for c in rig.depth} == {(640, 576)}
    dome_centre = np.array([0, 0, 1.0])
    names = [c.name for c in rig.cameras]
    assert len(set(names)) == len(names)
    for cam in rig.cameras:
        assert np.linalg.norm(cam.centre - dome_centre) == pytest.approx(3.0)
        np.testing.assert_allclose(cam.project(rig.target[None])[0], cam.K[:2, 2], atol=1e-6)
        # Upright: a point above the target is higher in the image.
        assert cam.project(rig.target[None] + [0, 0, 0.5])[0, 1] < cam.K[1, 2]
    heights = sorted({round(c.centre[2], 2) for c in rig.colour})
    assert len(heights) == 3 and heights[0] < 0.8 and heights[-1] > 2.5
    # A person of 1.95 m (a 0.3 m radius column) within 0.25 m of the centre is in every image.
    ring = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    body = np.array([[0.25 * np.cos(b) + 0.3 * np.cos(a), 0.25 * np.sin(b) + 0.3 * np.sin(a), z]
                     for b in ring for a in ring for z in (0.0, 1.0, 1.95)])
    for cam in rig.cameras:
        uv = cam.project(body)
        w, h = cam.size
        assert (uv[:, 0] > 0).all() and (uv[:, 0] < w).all() and (uv[:, 1] > 0).all() and (uv[:, 1] < h).all(), cam.name
    fov = np.degrees(2 * np.arctan(320 / rig.depth[0].K[0, 0]))
    assert 60 < fov < 80                                   # Kinect-like narrow field of view
    small = dome_rig(DomeOptions(colour_scale=0.25, depth_scale=0.5))
    assert small.colour[0].size == (480, 270) and small.depth[0].size == (320, 288)
    # Scaling keeps pixel-centre geometry: the target still projects to the image centre.
    np.testing.assert_allclose(small.colour[3].project(rig.target[None])[0], [239.5, 134.5], atol=1e-6)


def test_studio_file_round_trip_and_errors(tmp_path):
    rig = dome_rig(DomeOptions(n_colour=4, n_depth=2, distortion=(-0.1, 0.01, 0, 0, 0)))
    write_studio(tmp_path / "s.json", rig, DepthNoise(), SceneOptions(seed=3))
    back, noise, scene = read_studio(tmp_path / "s.json")
    assert noise == DepthNoise() and scene == SceneOptions(seed=3)
    assert [c.name for c in back.colour] == [c.name for c in rig.colour] and len(back.depth) == 2
    for a, b in zip(back.cameras, rig.cameras):
        np.testing.assert_allclose(a.P, b.P)
        np.testing.assert_allclose(a.dist, b.dist)
    data = json.loads((tmp_path / "s.json").read_text())
    del data["cameras"][1]["K"]
    (tmp_path / "bad.json").write_text(json.dumps(data))
    with pytest.raises(ValueError, match=r"bad.json: cameras/1: 'K' is a required property"):
        read_studio(tmp_path / "bad.json")
    data = json.loads((tmp_path / "s.json").read_text())
    data["cameras"][0]["R"] = [[1, 0, 0], [0, 1, 0], [0, 0, -1]]
    (tmp_path / "bad.json").write_text(json.dumps(data))
    with pytest.raises(ValueError, match=r"cameras/0: .*R: not a rotation"):
        read_studio(tmp_path / "bad.json")


def test_scene_is_seeded_and_stays_out_of_the_capture_area():
    a, b = static_scene(SceneOptions(seed=1)), static_scene(SceneOptions(seed=1))
    c = static_scene(SceneOptions(seed=2))
    assert len(a) == 7 and all(np.array_equal(x.vertices, y.vertices) for x, y in zip(a, b))
    assert not np.array_equal(a[1].vertices, c[1].vertices)
    for box in a[1:]:
        r = np.linalg.norm(box.vertices[:, :2], axis=1)
        assert r.min() > 0.5 and box.vertices[:, 2].min() == pytest.approx(0.0)
        assert (box.labels == Label.CLUTTER).all()
    assert (a[0].labels == Label.FLOOR).all() and np.allclose(a[0].vertices[:, 2], 0)


def test_vertex_rotations_recover_a_rigid_turn():
    from totalcapture.model.rotation import rodrigues
    from totalcapture.studio.ground_truth import vertex_rotations
    ball = trimesh.creation.icosphere(subdivisions=2)
    rot = rodrigues(np.array([0.3, -1.1, 0.7]))
    rest = np.asarray(ball.vertices) * [1.0, 0.6, 1.4]          # not a sphere: edges of all directions
    got = vertex_rotations(rest, rest @ rot.T + [1, 2, 3], np.asarray(ball.faces))
    np.testing.assert_allclose(got, np.broadcast_to(rot, got.shape), atol=1e-10)


# ---- with the ground-truth person (needs the MakeHuman assets) ------------------------------

@pytest.fixture(scope="module")
def person_setup(frank, ctx):
    from totalcapture.studio.ground_truth import make_person
    return frank, ctx, make_person(frank, ctx, seed=4)


def test_ground_truth_person_is_consistent_and_off_the_model(person_setup):
    from totalcapture.model.keypoint_regressors import regress
    from totalcapture.studio.ground_truth import _vertex_normals
    model, ctx, p = person_setup
    np.testing.assert_allclose(model.forward(p.params), p.model_vertices, atol=1e-9)
    assert p.vertices[:, 2].min() == pytest.approx(0.0, abs=1e-12)            # stands on the floor
    off = np.linalg.norm(p.skin - p.model_vertices, axis=1)
    assert 3.0 < np.sqrt((off ** 2).mean()) * 1e3 < 40.0                      # mm: outside the basis, still plausible
    assert {"shirt"} <= set(p.garments) and ({"trousers", "shorts"} & set(p.garments))
    assert (p.face_labels == Label.CLOTHES).sum() > 1000 and p.covered.any()
    assert not p.covered[p.face_labels != Label.SKIN].any()
    for conv, kp in p.keypoints.items():
        np.testing.assert_allclose(kp, regress(model.keypoint_regressors[conv], p.skin))
    # Upright: neck straight above the middle of the ankles.
    body = model.parts["body"]
    s = model.split(p.params)["body"]
    j = body.joint_positions(s["pose"], s["identity"], s["translation"])
    n = body.joint_names
    lean = j[n.index("neck_01")] - 0.5 * (j[n.index("foot_l")] + j[n.index("foot_r")])
    assert np.hypot(lean[0], lean[1]) < 1e-6 * np.linalg.norm(lean) + 1e-6
    # Clothes sit outside the skin (at least the gap, along the nearest skin normal).
    nb = body.num_vertices
    normals = _vertex_normals(p.skin, model.faces)[:nb]
    cloth = p.vertices[len(p.skin):]
    _, near = cKDTree(p.skin[:nb]).query(cloth)
    depth = np.einsum("ij,ij->i", cloth - p.skin[near], normals[near])
    assert depth.min() > 0.0 and np.mean(depth > 0.0079) > 0.999


def _raster_mask(camera, vertices, faces) -> np.ndarray:
    """The person's mask drawn from projected triangles with OpenCV (no ray casting)."""
    w, h = camera.size
    uv = camera.project(vertices)
    mask = np.zeros((h, w), np.uint8)
    tri = uv[faces]
    ok = np.isfinite(tri).all(axis=(1, 2))
    for t in np.round(tri[ok] * 16).astype(np.int32):      # 4 bits of sub-pixel precision
        cv2.fillConvexPoly(mask, t, 1, lineType=cv2.LINE_8, shift=4)   # one call each: fillPoly XORs overlaps
    return mask.astype(bool)


@pytest.mark.parametrize("dist", [(), (-0.22, 0.06, 0.0005, -0.0005, 0.0)])
def test_silhouettes_match_projected_mesh(person_setup, dist):
    _, _, p = person_setup
    rig = dome_rig(DomeOptions(n_colour=6, n_depth=0, distortion=dist))
    studio = Studio(rig, scene=[])
    cap = studio.capture(p, options=CaptureOptions(colour_scale=0.5, colour_images=False, noise=DepthNoise.none()))
    mesh = p.scene_mesh()
    kernel = np.ones((3, 3), np.uint8)
    for cam, sil in zip(cap.colour_cameras, cap.silhouettes):
        ref = _raster_mask(cam, mesh.vertices, mesh.faces)
        iou = (sil & ref).sum() / (sil | ref).sum()
        assert iou > 0.95, (cam.name, iou)
        # Every silhouette pixel is within a pixel of the drawn mesh and the other way round.
        assert (sil & ~cv2.dilate(ref.astype(np.uint8), kernel).astype(bool)).sum() < 0.003 * sil.sum()
        assert (ref & ~cv2.dilate(sil.astype(np.uint8), kernel).astype(bool)).sum() < 0.003 * ref.sum()
        # Projected vertices of the person fall on the silhouette unless hidden (none are: no clutter).
        uv = np.round(cam.project(mesh.vertices)).astype(int)
        w, h = cam.size
        inside = (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
        assert inside.all()
        near = cv2.dilate(sil.astype(np.uint8), kernel).astype(bool)
        assert near[uv[:, 1], uv[:, 0]].mean() > 0.995


def _surface_samples(p, count: int = 600_000) -> np.ndarray:
    """Points spread over the visible person surface by area (about 2 mm apart)."""
    m = p.scene_mesh()
    samples, _ = trimesh.sample.sample_surface(trimesh.Trimesh(m.vertices, m.faces, process=False), count, seed=0)
    return np.asarray(samples)


def test_capture_labels_floor_clutter_and_person(person_setup):
    _, _, p = person_setup
    studio = Studio.default(SceneOptions(seed=2), depth_scale=0.5)
    clean = studio.capture(p, seed=1, options=CaptureOptions(colour_scale=0.125, noise=DepthNoise.none(),
                                                                colour_images=False, depth_colour=False))
    tree = cKDTree(_surface_samples(p))
    dist, _ = tree.query(clean.merged.points[is_person(clean.merged.labels)])
    assert np.median(dist) < 0.0015 and np.percentile(dist, 99.9) < 0.005   # on it, up to the sampling
    cap = studio.capture(p, seed=1, options=CaptureOptions(colour_scale=0.125))
    m = cap.merged
    counts = {lab: int((m.labels == lab).sum()) for lab in Label}
    assert counts[Label.FLOOR] > 10000 and counts[Label.CLUTTER] > 1000 and counts[Label.FLYING] > 0
    person = is_person(m.labels)
    assert person.sum() > 5000 and counts[Label.CLOTHES] > 0 and counts[Label.SKIN] > 0
    assert counts[Label.NONE] == 0                                  # holes make no points
    # Person points lie on the person (up to sensor noise, 3 m away: 6.75 mm), floor points on
    # the floor, clutter points in the boxes.
    dist, _ = tree.query(m.points[person])
    assert np.median(dist) < 0.006 and np.percentile(dist, 99) < 0.03
    floor = m.points[m.labels == Label.FLOOR]
    assert np.abs(floor[:, 2]).max() < 0.05
    boxes = studio.scene[1:]
    clutter = m.points[m.labels == Label.CLUTTER]
    lo = np.min([b.vertices.min(0) for b in boxes], axis=0)
    hi = np.max([b.vertices.max(0) for b in boxes], axis=0)
    assert (clutter > lo - 0.05).all() and (clutter < hi + 0.05).all()
    # Each sensor's points carry its centre; every side of the person is seen.
    np.testing.assert_allclose(m.sensor_centre, [c.centre for c in cap.depth_cameras])
    for i, cloud in enumerate(cap.clouds):
        assert (m.sensor_index[m.labels >= 0] >= 0).all()
        np.testing.assert_allclose(cloud.sensor_centre, cap.depth_cameras[i].centre)
    centre = p.vertices.mean(axis=0)
    az = np.arctan2(*(m.points[person][:, [1, 0]] - centre[[1, 0]]).T)
    assert len(np.unique(np.floor((az + np.pi) / (np.pi / 4)))) == 8
    # Silhouettes are the person's pixels in the colour images.
    assert all(s.any() for s in cap.silhouettes) and cap.colour[0].shape == (*cap.silhouettes[0].shape, 3)


def test_full_resolution_frame(person_setup):
    """10 depth sensors at 640x576 and 30 silhouettes + colour images at 480x270 (the time is printed;
    speed is measured by benchmarks, not asserted in tests)."""
    _, _, p = person_setup
    studio = Studio.default()
    studio.capture(p, seed=0)                        # rays of every camera are made once
    t0 = time.perf_counter()
    cap = studio.capture(p, seed=1)
    total = time.perf_counter() - t0
    print(f"\nstudio frame: {total:.2f} s", {k: round(v, 2) for k, v in cap.timings.items()},
          f"{len(cap.merged)} points")
    assert cap.depth[0].shape == (576, 640) and cap.silhouettes[0].shape == (270, 480)

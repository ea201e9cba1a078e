"""Adam's learning steps on small cases with known answers: the cotangent Laplacian, the normal
displacement onto a cloud (a sphere inside a larger one), a registration that diverges, the
identity PCA and its held-out error against K, the detection-target regression, the options."""
from __future__ import annotations

import numpy as np
import pytest


def icosphere(radius: float, subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    """A closed, outward-oriented triangle sphere."""
    t = (1 + 5 ** 0.5) / 2
    v = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
         (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2), (10, 7, 6),
         (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10),
         (8, 6, 7), (9, 8, 1)]
    verts = [np.array(p, float) / np.linalg.norm(p) for p in v]
    faces = f
    for _ in range(subdivisions):
        cache: dict = {}

        def mid(a: int, b: int) -> int:
            key = (min(a, b), max(a, b))
            if key not in cache:
                m = verts[a] + verts[b]
                verts.append(m / np.linalg.norm(m))
                cache[key] = len(verts) - 1
            return cache[key]
        new = []
        for a, b, c in faces:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            new += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new
    return radius * np.array(verts), np.array(faces, dtype=np.int64)


# ---- registration ------------------------------------------------------------------------
def test_cotangent_laplacian_of_a_flat_grid():
    from totalcapture.adam.registration import cotangent_laplacian
    n = 6
    xs, ys = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 0.5, n))
    rng = np.random.default_rng(0)
    verts = np.stack([xs.ravel(), ys.ravel(), np.zeros(n * n)], axis=1)
    verts[:, :2] += rng.uniform(-0.02, 0.02, size=(n * n, 2))            # irregular, still flat
    faces = []
    for i in range(n - 1):
        for j in range(n - 1):
            a, b, c, d = i * n + j, i * n + j + 1, (i + 1) * n + j, (i + 1) * n + j + 1
            faces += [(a, b, d), (a, d, c)]
    c, areas = cotangent_laplacian(verts, np.array(faces))
    np.testing.assert_allclose(np.asarray(c.sum(axis=1)).ravel(), 0, atol=1e-12)
    np.testing.assert_allclose((c - c.T).toarray(), 0, atol=1e-12)
    interior = np.array([i * n + j for i in range(1, n - 1) for j in range(1, n - 1)])
    linear = 0.3 * verts[:, 0] - 1.7 * verts[:, 1] + 2.0                # harmonic: no curvature
    np.testing.assert_allclose((c @ linear)[interior], 0, atol=1e-10)
    tri = verts[np.array(faces)]
    total = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum() / 2
    assert areas.sum() == pytest.approx(total)


def test_displacement_brings_a_sphere_onto_the_cloud_without_fold_over():
    from totalcapture.adam.options import RegistrationOptions
    from totalcapture.adam.registration import displace
    verts, faces = icosphere(0.10, 3)
    rng = np.random.default_rng(1)
    d = rng.normal(size=(30000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d = d[d[:, 2] > 0]                                                   # the cloud sees the top half
    cloud = d * (0.11 + rng.normal(scale=0.001, size=(len(d), 1)))       # 1 cm outside, 1 mm noise
    out, observed, stats = displace(verts, faces, len(verts), cloud, RegistrationOptions(), "sphere")
    top = verts[:, 2] > 0.03
    assert observed[top].all() and not observed[verts[:, 2] < -0.02].any()
    radial = np.linalg.norm(out, axis=1) - 0.10
    assert np.abs(radial[top] - 0.01).mean() < 1e-3
    assert stats["flipped_triangles"] == 0
    assert np.all(radial > -RegistrationOptions().max_inward_m - 1e-12)


def test_a_frame_whose_cloud_is_elsewhere_is_a_named_registration_error(frank):
    from totalcapture.adam.options import RegistrationOptions
    from totalcapture.adam.registration import RegistrationError, register_frame
    from totalcapture.adam.training_set import FIT_CONVENTIONS, TrainingFrame
    from totalcapture.model.builder.adam_template import adam_template
    from totalcapture.model.keypoint_regressors import keypoint_regressors, regress
    from totalcapture.pointcloud.cloud import PointCloud
    x = frank.zero_params()
    v = frank.forward(x)
    regs = keypoint_regressors(frank)
    kp = {c: np.concatenate([regress(regs[c], v), np.ones((len(regs[c][0]) - 1, 1))], axis=1) for c in FIT_CONVENTIONS}
    far = PointCloud(points=np.random.default_rng(2).uniform([3, 3, 1], [4, 4, 2], size=(5000, 3)), source="far")
    frame = TrainingFrame(seed=123, frame=4, keypoints=kp, cloud=far, truth=None)
    with pytest.raises(RegistrationError, match=r"person 123 frame 4: registration diverged: only 0 cloud points"):
        register_frame(frank, adam_template(frank), frame, RegistrationOptions())


# ---- identity PCA ---------------------------------------------------------------------------
class _Person:
    def __init__(self, rest: np.ndarray, joints: np.ndarray):
        self.rest, self.joints = rest, joints


def _low_rank_people(rng, count: int, rank: int, n: int = 50, j: int = 6):
    mean_v, mean_j = rng.normal(size=(n, 3)), rng.normal(size=(j, 3))
    dirs_v, dirs_j = rng.normal(size=(rank, n, 3)), rng.normal(size=(rank, j, 3))
    scale = 0.1 / (1 + np.arange(rank))                                # decreasing spread
    c = rng.normal(size=(count, rank)) * scale
    return (mean_v + np.einsum("sr,rnc->snc", c, dirs_v), mean_j + np.einsum("sr,rjc->sjc", c, dirs_j))


def test_identity_pca_recovers_a_low_rank_shape_space():
    from totalcapture.adam.build import identity_space
    from totalcapture.model.builder.identity_pca import fit_identity_pca
    rng = np.random.default_rng(3)
    v, j = _low_rank_people(rng, 40, rank=5)
    train = [_Person(a, b) for a, b in zip(v[:30], j[:30])]
    held = [_Person(a, b) for a, b in zip(v[30:], j[30:])]
    pca, report = identity_space(train, held, 8)
    err = {int(k): e for k, e in report["heldout_mean_vertex_error_m"].items()}
    assert sorted(err) == [0, 1, 2, 5, 8]
    assert err[0] > err[1] > err[2] > err[5]
    assert err[5] < 1e-9 and err[8] < 1e-9                               # the five directions span them
    assert sum(report["explained_variance"][:5]) == pytest.approx(1.0)
    assert report["explained_variance"][0] > report["explained_variance"][1]
    again = fit_identity_pca(np.stack([p.rest for p in train]), np.stack([p.joints for p in train]), 8)
    np.testing.assert_array_equal(again.vertex_basis, pca.vertex_basis)  # signs fixed, reproducible
    coeffs = pca.project(v[30:], j[30:])
    rv, rj = pca.reconstruct(coeffs)
    np.testing.assert_allclose(rj, j[30:], atol=1e-9)                     # joints move with the shape
    with pytest.raises(ValueError, match="identity components: 30 requested but only 30 samples"):
        fit_identity_pca(v[:30], j[:30], 30)


# ---- detection-target regression ---------------------------------------------------------
def _regression_case(rng, frames: int = 60):
    """A grid of skin vertices moving rigidly and bending, a hand-built keypoint on one vertex and
    the detector's keypoint on a nearby weighted mean (a different place on the same region)."""
    from totalcapture.model.keypoint_regressors import regress
    xs, ys = np.meshgrid(np.linspace(-0.1, 0.1, 11), np.linspace(-0.1, 0.1, 11))
    rest = np.stack([xs.ravel(), ys.ravel(), np.zeros(121)], axis=1)
    base = (np.array([0, 1, 2], np.int32), np.array([60, 30], np.int32), np.array([1.0, 1.0]))   # two keypoints
    truth = (np.array([0, 3, 5], np.int32), np.array([61, 71, 72, 40, 41], np.int32), np.array([.5, .25, .25, .6, .4]))
    meshes = []
    for _ in range(frames):
        a = rng.normal(scale=0.4, size=3)
        k = np.linalg.norm(a)
        kx = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]]) / k
        r = np.eye(3) + np.sin(k) * kx + (1 - np.cos(k)) * kx @ kx
        bent = rest + np.stack([np.zeros(121), np.zeros(121), rng.normal(scale=0.3) * rest[:, 0] ** 2], axis=1)
        meshes.append(bent @ r.T + rng.normal(scale=0.3, size=3))
    meshes = np.array(meshes)
    targets = np.array([np.concatenate([regress(truth, m) + rng.normal(scale=2e-4, size=(2, 3)),
                                        np.ones((2, 1))], axis=1) for m in meshes])
    return rest, base, truth, meshes, targets


def test_regression_learns_where_the_detector_puts_its_keypoints():
    from totalcapture.adam.keypoint_regression import learn_regressor
    from totalcapture.model.keypoint_regressors import regress
    rng = np.random.default_rng(4)
    rest, base, truth, meshes, targets = _regression_case(rng)
    targets[5, 0, 3] = 0.0                       # a missing detection does not vote
    targets[6, 1, :3] += 1.0                     # nor does an outlier
    joints_of = [frozenset({0})] * 121
    reg, report = learn_regressor("test", "body", base, meshes, targets, rest, joints_of, 121)
    indptr, ids, w = reg
    assert (w > 0).all() and np.allclose(np.add.reduceat(w, indptr[:-1]), 1.0)
    assert report.keypoints == 2 and report.frames == 60
    assert report.after_m < 0.1 * report.before_m, report
    for k, (i0, w0) in enumerate([(base[1][0], 1.0), (base[1][1], 1.0)]):
        row = ids[indptr[k]:indptr[k + 1]]
        assert np.linalg.norm(rest[row] - rest[i0], axis=1).max() <= 0.08 + 1e-12   # local: the support radius
    for m in meshes[:10] + 0.05:                 # the learned keypoint follows the detector's on any frame
        np.testing.assert_allclose(regress(reg, m), regress(truth, m), atol=2e-3)


def test_regression_stays_within_the_bones_of_its_keypoint():
    from totalcapture.adam.keypoint_regression import learn_regressor
    rng = np.random.default_rng(5)
    rest, base, _, meshes, targets = _regression_case(rng)
    # vertices of the right half (x > 0) are skinned by another bone than keypoint 0's vertex
    joints_of = [frozenset({1}) if p[0] > 1e-9 else frozenset({0}) for p in rest]
    reg, _ = learn_regressor("test", "body", base, meshes, targets, rest, joints_of, 121)
    indptr, ids, _ = reg
    row = ids[indptr[0]:indptr[1]]
    assert (rest[row, 0] <= 1e-9).all()


# ---- options ---------------------------------------------------------------------------------
def test_options_are_checked_and_key_the_cache():
    from totalcapture.adam.options import AdamOptions
    with pytest.raises(ValueError, match=r"components: expected 1..people-1 \(69\), got 70"):
        AdamOptions(components=70)
    with pytest.raises(ValueError, match="people: expected at least 2"):
        AdamOptions(people=1)
    a, b = AdamOptions(), AdamOptions(workers=1)
    assert a.key("f", "r") == b.key("f", "r")                  # the worker count does not change the result
    assert a.key("f", "r") != AdamOptions(components=39).key("f", "r") != a.key("g", "r")
    assert AdamOptions.from_dict(AdamOptions.quick().as_dict()) == AdamOptions.quick()
    assert not set(a.training_seeds()) & set(a.heldout_seeds()) and min(a.training_seeds()) >= 10_000

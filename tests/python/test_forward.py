"""Forward and Jacobian through the Python API on a small random model; argument checking."""
from __future__ import annotations

import numpy as np
import pytest

from totalcapture import _core


def test_forward_matches_numpy(random_model):
    rng = np.random.default_rng(1)
    m = random_model
    args = (rng.normal(size=(m.num_joints, 3)), rng.normal(size=m.num_identity),
            rng.normal(size=m.num_expressions), rng.normal(size=3))
    np.testing.assert_allclose(m.forward(*args), m.forward_numpy(*args), atol=1e-12)
    ids = np.array([5, 0, 5, 17])
    np.testing.assert_allclose(m.forward(*args, vertex_ids=ids), m.forward_numpy(*args)[ids], atol=1e-12)


def test_jacobian_matches_central_differences(random_model):
    m = random_model
    rng = np.random.default_rng(2)
    pose, ident = rng.normal(size=(m.num_joints, 3)), rng.normal(size=m.num_identity)
    expr, trans = rng.normal(size=m.num_expressions), rng.normal(size=3)
    ids = np.arange(0, m.num_vertices, 7)
    _, jac = m.forward_with_jacobian(pose, ident, expr, trans, vertex_ids=ids)
    x = np.concatenate([pose.ravel(), ident, expr, trans])
    j3, k, e = 3 * m.num_joints, m.num_identity, m.num_expressions

    def f(x):
        return m.forward(x[:j3].reshape(-1, 3), x[j3:j3 + k], x[j3 + k:j3 + k + e], x[j3 + k + e:],
                         vertex_ids=ids)

    h = 1e-6
    num = np.stack([(f(x + h * d) - f(x - h * d)) / (2 * h) for d in np.eye(len(x))], axis=-1)
    assert jac.shape == (len(ids), 3, m.num_params)
    np.testing.assert_allclose(jac, num, atol=1e-7 * max(1.0, np.abs(num).max()))


@pytest.mark.parametrize("kwargs, match", [
    (dict(pose=np.zeros((6, 3))), "pose"),
    (dict(pose=np.full((7, 3), np.nan)), "pose"),
    (dict(identity=np.array([np.inf, 0, 0, 0])), "identity"),
    (dict(expression=np.zeros(2)), "expression"),
    (dict(translation=["a", "b", "c"]), "translation"),
    (dict(vertex_ids=np.array([0, 999])), "vertex_ids"),
    (dict(vertex_ids=np.array([0.5])), "vertex_ids"),
    (dict(pose=np.zeros((7, 3), dtype=bool)), "pose"),
    (dict(identity=np.zeros(4, dtype=complex)), "identity"),
])
def test_bad_arguments_raise_value_error_naming_them(random_model, kwargs, match):
    with pytest.raises(ValueError, match=match):
        random_model.forward(**kwargs)


@pytest.mark.parametrize("kwargs, match", [
    (dict(pose=np.zeros((6, 3))), "pose"),
    (dict(pose=np.full((7, 3), np.nan)), "pose"),
    (dict(pose=np.zeros((7, 3), dtype=object)), "pose"),
    (dict(pose=np.zeros((7, 3)), identity=np.zeros(5)), "identity"),
    (dict(pose=np.zeros((7, 3)), vertex_ids=np.array([-1])), "vertex_ids"),
])
def test_core_refuses_bad_arguments_too(random_model, kwargs, match):
    core = random_model.core()
    with pytest.raises(ValueError, match=match):
        core.forward(**kwargs)


def test_core_refuses_inconsistent_models(random_model):
    m = random_model
    bad_parents = m.parents.copy()
    bad_parents[3] = 5
    with pytest.raises(ValueError, match="parents"):
        _core.LbsModel(m.vertices, m.faces, bad_parents, m.joints, m.skin_indptr, m.skin_joints,
                       m.skin_weights, m.identity_basis, m.identity_joint_basis, m.expression_basis)
    with pytest.raises(ValueError, match="skin_indptr|vertices"):
        _core.LbsModel(m.vertices[:-1], m.faces, m.parents, m.joints, m.skin_indptr, m.skin_joints,
                       m.skin_weights, m.identity_basis, m.identity_joint_basis, m.expression_basis)


def test_gil_is_released_so_threads_overlap(random_model):
    """Forward runs in Python threads side by side (no deadlock, same results)."""
    from concurrent.futures import ThreadPoolExecutor
    m = random_model
    rng = np.random.default_rng(0)
    poses = [rng.normal(size=(m.num_joints, 3)) for _ in range(8)]
    with ThreadPoolExecutor(4) as pool:
        got = list(pool.map(lambda p: m.forward(p), poses))
    for p, g in zip(poses, got):
        np.testing.assert_array_equal(g, m.forward(p))

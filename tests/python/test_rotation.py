"""numpy angle-axis helpers: round trips everywhere, including near 0 and near pi."""
from __future__ import annotations

import numpy as np

from totalcapture.model.rotation import angle_axis_from_matrix, rodrigues


def test_round_trip_all_angles():
    rng = np.random.default_rng(0)
    axes = [a / np.linalg.norm(a) for a in rng.normal(size=(6, 3))] + [np.array([0.0, 0.0, 1.0])]
    angles = list(np.pi - np.logspace(-9, -1, 30)) + [np.pi, 3.0, 1.0, 1e-3, 1e-8, 0.0]
    for a in angles:
        for ax in axes:
            r = rodrigues(a * ax)
            assert np.abs(rodrigues(angle_axis_from_matrix(r)) - r).max() < 1e-12, a
            if a < np.pi - 1e-6:
                np.testing.assert_allclose(angle_axis_from_matrix(r), a * ax, atol=1e-9)


def test_rodrigues_is_a_rotation():
    r = rodrigues(np.random.default_rng(1).normal(size=(50, 3)))
    np.testing.assert_allclose(r @ np.swapaxes(r, 1, 2), np.broadcast_to(np.eye(3), r.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-12)

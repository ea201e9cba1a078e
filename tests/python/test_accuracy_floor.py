"""The linearised Bayes floor: on a linear-Gaussian problem its covariance is the posterior
mean's error, which no other estimator beats; fit_frame stays near the floor of its synthetic
frames."""
from __future__ import annotations

import numpy as np
import pytest

from totalcapture.evaluation.accuracy_floor import expected_point_errors, point_error_covariances, posterior_covariance
from totalcapture.fitting import fit_frame


def linear_problem(seed: int = 0, points: int = 6, params: int = 9):
    rng = np.random.default_rng(seed)
    J = rng.normal(size=(3 * points, params))
    B = rng.normal(size=(params, params - 3))          # a singular prior, as a sampler's can be
    S = 0.3 * B @ B.T / params
    S[0, :] = S[:, 0] = 0.0
    S[0, 0] = 1e2                                      # one flat ("root") parameter
    observed = np.repeat(rng.random(points) > 0.3, 3)
    sd = rng.uniform(0.05, 0.2, size=3 * points)
    return rng, J, S, observed, sd


def floor(J, S, observed, sd) -> np.ndarray:
    """(3K, 3K) error covariance of every point's coordinates."""
    return J @ posterior_covariance(J[observed], S, sd[observed]) @ J.T


def test_floor_is_the_error_of_the_posterior_mean_and_beats_least_squares() -> None:
    rng, J, S, observed, sd = linear_problem()
    C = floor(J, S, observed, sd)
    m = rng.normal(size=J.shape[1])
    n = 40000
    L = np.linalg.cholesky(S + 1e-12 * np.eye(len(S)))
    x = m + rng.normal(size=(n, len(S))) @ L.T
    y = x @ J.T + rng.normal(size=(n, J.shape[0])) * sd
    Jo, R = J[observed], np.diag(sd[observed] ** 2)
    gain = S @ Jo.T @ np.linalg.inv(Jo @ S @ Jo.T + R)
    xhat = m + (y[:, observed] - m @ Jo.T) @ gain.T
    err = (x - xhat) @ J.T                             # every point's error, the unseen ones too
    emp = err.T @ err / n
    assert np.allclose(emp, C, atol=0.03 * np.abs(C).max())
    # Per-point expected distances agree with the sampled errors.
    d = np.linalg.norm(err.reshape(n, -1, 3), axis=2).mean(axis=0)
    blocks = point_error_covariances(J, posterior_covariance(J[observed], S, sd[observed]))
    assert np.allclose(blocks, [C[3 * k:3 * k + 3, 3 * k:3 * k + 3] for k in range(len(blocks))])
    assert np.allclose(expected_point_errors(blocks), d, rtol=0.03)
    # Least squares with a weak ridge (a fit that ignores the prior) does worse on average.
    A = Jo.T @ np.linalg.inv(R) @ Jo + 1e-6 * np.eye(len(S))
    xls = np.linalg.solve(A, (Jo.T @ np.linalg.inv(R) @ y[:, observed].T)).T
    els = (x - xls) @ J.T
    assert np.trace(els.T @ els / n) > 1.2 * np.trace(C)


def test_floor_grows_as_points_go_missing_and_is_the_prior_without_any() -> None:
    _, J, S, observed, sd = linear_problem(seed=1)
    full = floor(J, S, np.ones_like(observed), sd)
    part = floor(J, S, observed, sd)
    none = floor(J, S, np.zeros_like(observed), sd)
    assert np.trace(full) < np.trace(part) < np.trace(none)
    assert np.allclose(none, J @ S @ J.T)
    assert np.linalg.eigvalsh(part - full).min() > -1e-9          # never better with less data


def test_mismatched_shapes_are_refused() -> None:
    _, J, S, observed, sd = linear_problem()
    with pytest.raises(ValueError, match="prior_cov"):
        posterior_covariance(J, S[:-1, :-1], sd)
    with pytest.raises(ValueError, match="noise_sd"):
        posterior_covariance(J, S, sd[:-1])


@pytest.mark.parametrize("conventions, most", [(["body25"], 1.10),
                                               (["body25", "hand21_left", "hand21_right", "face70"], 1.25)])
def test_fits_stay_near_the_floor_of_the_synthetic_frames(frank, ctx, conventions, most):
    """fit_frame's keypoint error on the benchmark's kind of frame (10/5/2 mm noise, 10 % missing)
    against the floor of the same frames: on 100 frames 1.03x (BODY_25) and 1.13x (all keypoints)."""
    from totalcapture.evaluation.accuracy_floor import frame_floor, sampler_covariance
    from totalcapture.keypoints.groups import group_of
    from totalcapture.model.keypoint_regressors import keypoint_regressors
    from totalcapture.synthetic.frames import DEFAULT_SIGMA_M, make_frame
    regs = keypoint_regressors(frank)
    S = sampler_covariance(frank, draws=5000)
    floor, fit = [], []
    for seed in range(8):
        f = make_frame(frank, seed, conventions, missing=0.1, ctx=ctx)
        r = fit_frame(frank, {c: f.keypoints[c] for c in conventions})
        e, _, _ = frame_floor(frank._core_model, regs, S, f.params, {c: f.keypoints[c] for c in conventions},
                              {c: DEFAULT_SIGMA_M[group_of(c)] for c in conventions})
        floor.append(e.mean())
        fit.append(np.concatenate([np.linalg.norm(r.keypoints[c] - f.clean[c], axis=1) for c in conventions]).mean())
    ratio = np.mean(fit) / np.mean(floor)
    print(f"{'+'.join(conventions)}: fit {np.mean(fit) * 1e3:.2f} mm, floor {np.mean(floor) * 1e3:.2f} mm, {ratio:.3f}x")
    assert 0.9 < ratio < most

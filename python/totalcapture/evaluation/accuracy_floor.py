"""The lowest error a per-frame fit can expect on synthetic frames: the linearised Bayes floor.

A synthetic frame draws parameters x from the sampler's distribution (covariance S) and observes
keypoints y = k(x) + noise (independent, sd sigma per coordinate) with some points missing. Near
the truth k(x) ≈ k(x0) + J (x - x0). Given the observed rows J_o of J and their noise
R = diag(sigma^2), the parameters' posterior covariance is

    P = S - S J_o^T (J_o S J_o^T + R)^-1 J_o S

and any point's error covariance (a keypoint, observed or missing, or a mesh vertex) J_v P J_v^T.
With a Gaussian prior of covariance S that is the error of the posterior mean, the least any
estimator has on average. The sampler's own distribution is not Gaussian (joint angles clipped
to their limits), so for it the floor is the least error of any estimator linear in the
keypoints; a non-linear one can gain a little from, say, a hard joint limit. Set beside a
fitter's error on the same frames, it says how much better fitting could still gain, and how
much only more informative data or a different benchmark could.

This is the Kalman (covariance) form, so S may be singular, and a parameter the data pins down
(the root's rotation and translation) takes a flat prior as a large variance.
"""
from __future__ import annotations

import numpy as np

FLAT_VARIANCE = 1e2    # rad^2 and m^2: no prior on the root's rotation and the translation


def posterior_covariance(J_observed: np.ndarray, prior_cov: np.ndarray, noise_sd: np.ndarray) -> np.ndarray:
    """(P, P) covariance of the parameters' posterior given the observed coordinates:
    S - S J_o^T (J_o S J_o^T + R)^-1 J_o S. J_observed: (n, P) Jacobian of the observed
    coordinates; noise_sd: (n,) their noise sd."""
    J = np.asarray(J_observed, dtype=np.float64)
    S = np.asarray(prior_cov, dtype=np.float64)
    if J.ndim != 2 or S.shape != (J.shape[1], J.shape[1]):
        raise ValueError(f"J_observed {J.shape} and prior_cov {S.shape} do not match")
    if np.shape(noise_sd) != (J.shape[0],):
        raise ValueError(f"noise_sd {np.shape(noise_sd)} needs one entry per row of J_observed {J.shape}")
    if not np.all(np.asarray(noise_sd) > 0):
        raise ValueError("noise_sd: every observed coordinate needs a noise sd > 0 (a noiseless one has no floor)")
    if J.shape[0] == 0:
        return S.copy()
    SJt = S @ J.T                                                  # (P, n)
    innov = J @ SJt + np.diag(np.asarray(noise_sd, dtype=np.float64) ** 2)
    P = S - SJt @ np.linalg.solve(innov, SJt.T)
    return 0.5 * (P + P.T)


def point_error_covariances(J_points: np.ndarray, posterior: np.ndarray) -> np.ndarray:
    """(K, 3, 3) error covariance of K 3D points, any points of the model (keypoints, observed or
    missing, or mesh vertices), from their (3K, P) Jacobian and the posterior covariance."""
    J = np.asarray(J_points, dtype=np.float64).reshape(-1, 3, posterior.shape[0])
    return np.einsum("kap,pq,kbq->kab", J, posterior, J, optimize=True)


def expected_point_errors(blocks: np.ndarray, samples: int = 4000, seed: int = 0) -> np.ndarray:
    """(K,) expected distance |e_k| of each 3D point's error e_k ~ N(0, C_k) (the MPJPE
    measure, not its square), by sampling with a fixed seed."""
    z = np.random.default_rng(seed).normal(size=(samples, 3))
    w = np.sqrt(np.clip(np.linalg.eigvalsh(blocks), 0.0, None))   # |V z'| = |z'|: only the spectrum
    out = np.empty(len(w))
    for s in range(0, len(w), 256):                                # bounded memory for a whole mesh
        out[s:s + 256] = np.linalg.norm(z[None] * w[s:s + 256, None, :], axis=2).mean(axis=1)
    return out


def sampler_covariance(model, draws: int = 20000, seed: int = 12345) -> np.ndarray:
    """(P, P) covariance of the synthetic frames' parameters: the frame sampler's draws (identities
    standard normal, as the sampler draws them; the frames' MakeHuman phenotypes project to a
    whitened PCA, sd 0.7-1.4 per component), flat for the root's rotation and the translation."""
    from ..synthetic.frames import FRAME_SAMPLER
    from ..synthetic.pose_sampler import sample_params
    rng = np.random.default_rng(seed)
    X = np.stack([sample_params(model, rng, FRAME_SAMPLER) for _ in range(draws)])
    S = np.cov(X, rowvar=False)
    bp, tr = model.block("body_pose"), model.block("translation")
    for idx in (np.arange(bp.start, bp.start + 3), np.arange(tr.start, tr.stop)):
        S[idx, :] = 0.0
        S[:, idx] = 0.0
        S[idx, idx] = FLAT_VARIANCE
    return S


def keypoint_jacobian(core, regs: dict, conventions, params: np.ndarray) -> np.ndarray:
    """(3K, P) d keypoints / d params over the conventions in order, from the C++ model's analytic
    vertex Jacobian (`core.forward_with_jacobian`) and the keypoint regressors (CSR)."""
    ids = np.unique(np.concatenate([regs[c][1] for c in conventions]))
    _, dv = core.forward_with_jacobian(params, ids)          # (n, 3, P)
    rows = []
    for c in conventions:
        indptr, vid, w = regs[c]
        local = np.searchsorted(ids, vid)
        for k in range(len(indptr) - 1):
            s = slice(indptr[k], indptr[k + 1])
            rows.append(np.einsum("v,vap->ap", w[s], dv[local[s]]))
    return np.concatenate(rows, axis=0)


def frame_floor(core, regs: dict, prior_cov: np.ndarray, params: np.ndarray, keypoints: dict,
                noise_sd: dict, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One synthetic frame's floor, linearised at its true `params`: the (K,) expected error of
    every keypoint of `keypoints` (convention -> (N, 4), NaN or confidence 0 missing), in their
    order, the (K,) missing mask, and the (P, P) posterior covariance (for `vertex_floor`).
    `noise_sd`: convention -> the noise sd of its coordinates."""
    conventions = list(keypoints)
    J = keypoint_jacobian(core, regs, conventions, params)
    missing = np.concatenate([~(np.isfinite(a).all(axis=1) & (np.nan_to_num(a[:, 3]) > 0)) for a in keypoints.values()])
    sd = np.concatenate([np.full(3 * len(keypoints[c]), noise_sd[c]) for c in conventions])
    seen = np.repeat(~missing, 3)
    P = posterior_covariance(J[seen], prior_cov, sd[seen])
    return expected_point_errors(point_error_covariances(J, P), seed=seed), missing, P


def vertex_floor(core, params: np.ndarray, posterior: np.ndarray, chunk: int = 2000) -> float:
    """Mean expected vertex error over the unified mesh, in chunks of vertices (their Jacobian is
    (n, 3, P))."""
    n = core.num_unified
    err = [expected_point_errors(point_error_covariances(
        core.forward_with_jacobian(params, np.arange(s, min(s + chunk, n)))[1], posterior)) for s in range(0, n, chunk)]
    return float(np.concatenate(err).mean())


"""Identity PCA: a linear shape space learned from sampled MakeHuman phenotypes.

Each training sample is one person's rest mesh (part vertices) together with the rig joints
computed on that mesh, so joints move with identity exactly as the rig places them. Components
are scaled by their standard deviation, so identity coefficients are standard normal.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class IdentityPCA:
    mean_vertices: np.ndarray   # (N, 3)
    mean_joints: np.ndarray     # (J, 3)
    vertex_basis: np.ndarray    # (N, 3, K)
    joint_basis: np.ndarray     # (J, 3, K)
    explained_variance: np.ndarray  # (K,) fraction of total variance per component
    std: np.ndarray             # (K,) standard deviation of each component (metres)

    def project(self, vertices: np.ndarray, joints: np.ndarray) -> np.ndarray:
        """Least-squares identity coefficients of (S, N, 3) vertices and (S, J, 3) joints."""
        x = _stack(vertices - self.mean_vertices, joints - self.mean_joints)
        b = _stack_basis(self.vertex_basis, self.joint_basis)
        coeffs, *_ = np.linalg.lstsq(b, x.T, rcond=None)
        return coeffs.T

    def reconstruct(self, coeffs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        v = self.mean_vertices + np.einsum("nck,sk->snc", self.vertex_basis, coeffs)
        j = self.mean_joints + np.einsum("jck,sk->sjc", self.joint_basis, coeffs)
        return v, j

    def mean_vertex_error(self, vertices: np.ndarray, joints: np.ndarray) -> np.ndarray:
        """Per-sample mean vertex distance (metres) after projecting onto the basis."""
        v, _ = self.reconstruct(self.project(vertices, joints))
        return np.linalg.norm(v - vertices, axis=-1).mean(axis=1)


def _stack(v: np.ndarray, j: np.ndarray) -> np.ndarray:
    return np.concatenate([v.reshape(len(v), -1), j.reshape(len(j), -1)], axis=1)


def _stack_basis(vb: np.ndarray, jb: np.ndarray) -> np.ndarray:
    k = vb.shape[-1]
    return np.concatenate([vb.reshape(-1, k), jb.reshape(-1, k)], axis=0)


def fit_identity_pca(vertices: np.ndarray, joints: np.ndarray, components: int) -> IdentityPCA:
    """PCA of (S, N, 3) sample vertices and (S, J, 3) sample joints, keeping `components`."""
    s, n, _ = vertices.shape
    jn = joints.shape[1]
    if components > s - 1:
        raise ValueError(f"identity components: {components} requested but only {s} samples")
    mean_v, mean_j = vertices.mean(axis=0), joints.mean(axis=0)
    x = _stack(vertices - mean_v, joints - mean_j)
    # SVD of the small Gram matrix side: S x S, with S << 3N.
    _, sing, vt = np.linalg.svd(x, full_matrices=False)
    std = sing / np.sqrt(s - 1)
    total = float((std ** 2).sum()) or 1.0
    k = components
    basis = (vt[:k] * std[:k, None]).T  # (3N + 3J, K)
    # Fix each component's sign (largest entry positive) so builds are reproducible across BLAS.
    flip = np.sign(basis[np.abs(basis).argmax(axis=0), np.arange(k)])
    basis *= np.where(flip == 0, 1.0, flip)
    return IdentityPCA(
        mean_vertices=mean_v, mean_joints=mean_j,
        vertex_basis=np.ascontiguousarray(basis[: 3 * n].reshape(n, 3, k)),
        joint_basis=np.ascontiguousarray(basis[3 * n:].reshape(jn, 3, k)),
        explained_variance=std[:k] ** 2 / total, std=std[:k],
    )

"""Register one training frame (METHOD.md 4): Frank fitted to its keypoints and cloud (ICP), then
the per-vertex displacement along the normal that brings the mesh onto the cloud, one sparse
linear system with Laplace-Beltrami smoothing,

    [N ; √s W L N] Δ = [P − V ; 0]   (least squares; C the data weights, μ a weak pull to 0)
    (C + s (L N)ᵀ W² (L N) + μ I) Δ = C d,

where N stacks the unit vertex normals, L is the cotangent Laplace-Beltrami operator of the fitted
mesh (scaled by the squared mean edge length, so `smoothing` is in units of the mesh), W the
vertex areas' square roots, and d_i the offset along n_i to the cloud: the median of the cloud
points within a thin cylinder around the vertex's normal line. A vertex with too few such points
gets no data term and follows its neighbours (no displacement where no point matches, far from
any). A displacement that would flip a triangle is smoothed harder there until none does. The
displaced mesh is then un-posed with Adam's skinning (adam_template.unpose).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import spsolve
from scipy.spatial import cKDTree

from ..fitting import FitError, FitResult, fit_frame
from ..model.frank_model import FrankModel
from ..model.builder.adam_template import AdamTemplate, adam_pose, identity_only, rest_joints, unpose
from .options import RegistrationOptions
from .training_set import FIT_CONVENTIONS, TrainingFrame


FLIP_ROUNDS = 8    # solves that smooth harder around folded triangles before the frame is given up


class RegistrationError(ValueError):
    """A training frame that cannot be registered; the message names the person and the frame."""


@dataclass
class RegisteredFrame:
    seed: int
    frame: int
    frank_params: np.ndarray          # Frank's fit (keypoints + ICP)
    posed: np.ndarray                 # (N_U, 3) the displaced mesh, posed as the frame
    rest: np.ndarray                  # (N_U, 3) un-posed (Adam's skinning), expression taken off
    joints: np.ndarray                # (J, 3) Adam's rest joints at the fit's identity
    observed: np.ndarray              # (N_U,) bool: the vertex had a data term
    stats: dict = field(default_factory=dict)


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    tri = vertices[faces]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    vn = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(vn, faces[:, k], fn)
    return vn / np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-12)


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    tri = vertices[faces]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    return fn / np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-18)


def cotangent_laplacian(vertices: np.ndarray, faces: np.ndarray) -> tuple[sp.csr_matrix, np.ndarray]:
    """(C, A): the cotangent stiffness matrix (N x N, rows sum to 0, C_ij = (cot α + cot β) / 2)
    and the barycentric vertex areas; the Laplace-Beltrami operator is A⁻¹ C."""
    n = len(vertices)
    rows, cols, vals = [], [], []
    tri = vertices[faces]
    for k in range(3):
        i, j, o = faces[:, (k + 1) % 3], faces[:, (k + 2) % 3], faces[:, k]    # edge (i, j) opposite o
        u, v = vertices[i] - vertices[o], vertices[j] - vertices[o]
        cot = np.einsum("ij,ij->i", u, v) / np.maximum(np.linalg.norm(np.cross(u, v), axis=1), 1e-18)
        rows += [i, j]
        cols += [j, i]
        vals += [0.5 * cot, 0.5 * cot]
    c = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)).tocsr()
    c = c - sp.diags(np.asarray(c.sum(axis=1)).ravel())
    area = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1) / 2
    areas = np.bincount(faces.ravel(), weights=np.repeat(area / 3, 3), minlength=n)
    return c, areas


def smoothing_operator(vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray) -> sp.csr_matrix:
    """(L N)ᵀ W² (L N) over the skin: the integrated squared Laplacian of the displacement field
    n_i δ_i, in units of the mesh (L scaled by the squared mean edge length)."""
    c, areas = cotangent_laplacian(vertices, faces)
    areas = np.maximum(areas, areas[areas > 0].min() if (areas > 0).any() else 1e-12)
    e = vertices[faces]
    h2 = float(np.mean(np.linalg.norm(e[:, 1] - e[:, 0], axis=1)) ** 2)
    lb = sp.diags(h2 / areas) @ c                      # dimensionless Laplace-Beltrami
    w2 = sp.diags(areas / areas.mean())
    out = None
    for k in range(3):
        b = lb @ sp.diags(normals[:, k])
        term = b.T @ w2 @ b
        out = term if out is None else out + term
    return out.tocsr()


def person_points(cloud_points: np.ndarray, mesh: np.ndarray, o: RegistrationOptions) -> np.ndarray:
    """The cloud points that can be the person: above the floor and within crop_m of the mesh."""
    pts = cloud_points[cloud_points[:, 2] > o.floor_m]
    lo, hi = mesh.min(0) - o.crop_m, mesh.max(0) + o.crop_m
    pts = pts[np.all((pts > lo) & (pts < hi), axis=1)]
    d, _ = cKDTree(mesh).query(pts, distance_upper_bound=o.crop_m)
    return pts[np.isfinite(d)]


def normal_offsets(tree: cKDTree, points: np.ndarray, at: np.ndarray, base: np.ndarray, normals: np.ndarray,
                   o: RegistrationOptions) -> tuple[np.ndarray, np.ndarray]:
    """Per vertex the offset d along its normal (from `base`) to the cloud and its number of votes:
    the cloud points near `at` (the current displaced position) within cylinder_radius_m of the
    normal line, their median offset."""
    k = min(o.neighbours, len(points))
    _, idx = tree.query(at, k=k)
    rel = points[idx] - base[:, None, :]                       # (n, k, 3)
    t = np.einsum("nkc,nc->nk", rel, normals)
    radial = np.linalg.norm(rel - t[..., None] * normals[:, None, :], axis=2)
    ok = (radial < o.cylinder_radius_m) & (t > -o.max_inward_m) & (t < o.max_displacement_m)
    votes = ok.sum(axis=1)
    t = np.where(ok, t, np.nan)
    with np.errstate(all="ignore"):
        d = np.nanmedian(np.where(votes[:, None] > 0, t, 0.0), axis=1)
    return np.where(votes > 0, d, 0.0), votes


def ray_hits(tree: cKDTree, base: np.ndarray, normals: np.ndarray, o: RegistrationOptions) -> np.ndarray:
    """Per vertex the offset along its normal line, within [-max_inward_m, max_displacement_m], of
    the nearest place where the line passes within cylinder_radius_m of a cloud point (0 where it
    passes none): where a garment far off the body (a skirt, long hair) starts to be searched for,
    which the cloud points nearest the vertex would never show."""
    step = o.cylinder_radius_m
    ts = np.arange(-o.max_inward_m, o.max_displacement_m + 1e-9, step)
    ts = ts[np.argsort(np.abs(ts), kind="stable")]                     # nearest first
    samples = base[:, None, :] + ts[None, :, None] * normals[:, None, :]  # (n, S, 3)
    dist, _ = tree.query(samples.reshape(-1, 3), distance_upper_bound=step)
    hit = np.isfinite(dist).reshape(len(base), len(ts))
    first = np.argmax(hit, axis=1)
    return np.where(hit.any(axis=1), ts[first], 0.0)


def solve_displacement(smooth: sp.csr_matrix, d: np.ndarray, weights: np.ndarray, o: RegistrationOptions,
                       extra_smoothing: np.ndarray) -> np.ndarray:
    """Δ of (C + s Sᵀ S + μ I) Δ = C d, with each vertex's smoothing raised by `extra_smoothing`."""
    n = len(d)
    boost = sp.diags(np.sqrt(extra_smoothing))
    a = sp.diags(weights) + o.smoothing * (boost @ smooth @ boost) + o.decay * sp.identity(n)
    delta = spsolve(a.tocsc(), weights * d)
    return np.clip(delta, -o.max_inward_m, o.max_displacement_m)


def displace(mesh: np.ndarray, faces: np.ndarray, skin: int, cloud: np.ndarray, o: RegistrationOptions,
             where: str) -> tuple[np.ndarray, np.ndarray, dict]:
    """The displaced skin (mesh with δ n added to its first `skin` vertices), the observed vertices
    and the solve's statistics."""
    skin_faces = faces[(faces < skin).all(axis=1)]
    v = mesh[:skin]
    normals = vertex_normals(v, skin_faces)
    smooth = smoothing_operator(v, skin_faces, normals)
    tree = cKDTree(cloud)
    delta = np.zeros(skin)
    extra = np.ones(skin)
    before = face_normals(v, skin_faces)
    votes = np.zeros(skin, dtype=int)
    start = ray_hits(tree, v, normals, o)      # the first round searches where each normal meets the cloud
    for r in range(o.rounds):
        at = v + (start if r == 0 else delta)[:, None] * normals
        d, votes = normal_offsets(tree, cloud, at, v, normals, o)
        weights = np.where(votes >= o.min_votes, np.minimum(votes, 10) / 10.0, 0.0)
        delta = solve_displacement(smooth, d, weights, o, extra)
    flipped = 0
    for _ in range(FLIP_ROUNDS):                              # no fold-over: smooth harder where one flips
        after = face_normals(v + delta[:, None] * normals, skin_faces)
        bad = np.einsum("ij,ij->i", before, after) <= 0
        flipped = int(bad.sum())
        if not flipped:
            break
        around = np.isin(skin_faces, np.unique(skin_faces[bad])).any(axis=1)   # the flipped faces and their ring
        extra[np.unique(skin_faces[around])] *= 10.0
        delta = solve_displacement(smooth, d, weights, o, extra)
    if flipped:
        raise RegistrationError(f"{where}: the displacement folds {flipped} triangles over even smoothed")
    out = mesh.copy()
    out[:skin] = v + delta[:, None] * normals
    observed = np.zeros(len(mesh), dtype=bool)
    observed[:skin] = votes >= o.min_votes
    stats = {"observed_fraction": float(observed[:skin].mean()), "mean_displacement_m": float(delta.mean()),
             "max_displacement_m": float(delta.max()), "min_displacement_m": float(delta.min()),
             "flipped_triangles": flipped, "smoothed_harder": int((extra > 1).sum())}
    return out, observed, stats


def cloud_to_mesh(points: np.ndarray, mesh: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Per point the distance to the mesh's tangent plane at its nearest vertex (the surface
    distance of a smooth, fine mesh)."""
    _, idx = cKDTree(mesh).query(points)
    return np.abs(np.einsum("ij,ij->i", points - mesh[idx], normals[idx]))


def frank_fit(frank: FrankModel, frame: TrainingFrame) -> FitResult:
    kp = {c: frame.keypoints[c] for c in FIT_CONVENTIONS}
    try:
        return fit_frame(frank, kp, cloud=frame.cloud)
    except FitError as e:
        raise RegistrationError(f"person {frame.seed} frame {frame.frame}: Frank cannot be fitted: {e}") from None


def register_frame(frank: FrankModel, tmpl: AdamTemplate, frame: TrainingFrame,
                   o: RegistrationOptions) -> RegisteredFrame:
    """Frank's fit, the displacement onto the cloud and the un-posing of one training frame.
    Raises RegistrationError naming the person and frame when the fit or the displacement diverges."""
    where = f"person {frame.seed} frame {frame.frame}"
    fit = frank_fit(frank, frame)
    mesh = np.asarray(fit.vertices)
    cloud = person_points(frame.cloud.points, mesh[:tmpl.skin_vertices], o)
    if len(cloud) < 1000:
        raise RegistrationError(f"{where}: registration diverged: only {len(cloud)} cloud points near the fitted mesh")
    skin_faces = frank.faces[(frank.faces < tmpl.skin_vertices).all(axis=1)]
    fit_distance = float(np.median(cloud_to_mesh(cloud, mesh[:tmpl.skin_vertices],
                                                 vertex_normals(mesh[:tmpl.skin_vertices], skin_faces))))
    if fit_distance > o.diverged_m:
        raise RegistrationError(f"{where}: registration diverged: the fit is {fit_distance * 1e3:.0f} mm (median) "
                                f"from the cloud, more than {o.diverged_m * 1e3:.0f} mm")
    posed, observed, stats = displace(mesh, frank.faces, tmpl.skin_vertices, cloud, o, where)
    ident = identity_only(frank, fit.params)
    joints = rest_joints(frank, tmpl, ident)
    rest = unpose(tmpl, posed, joints, adam_pose(frank, tmpl, fit.params))
    if not np.isfinite(rest).all():
        raise RegistrationError(f"{where}: registration diverged: the un-posed mesh is not finite")
    stats["fit_to_cloud_median_m"] = fit_distance
    stats["icp_applied"] = fit.icp is not None
    return RegisteredFrame(frame.seed, frame.frame, fit.params, posed, rest, joints, observed, stats)


def mesh_to_cloud(mesh: np.ndarray, normals: np.ndarray, observed: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Per observed vertex the distance from its nearest cloud point's position to the vertex's
    tangent plane: how far the displaced mesh lies from the cloud where the cloud sees it."""
    _, idx = cKDTree(points).query(mesh[observed])
    return np.abs(np.einsum("ij,ij->i", points[idx] - mesh[observed], normals[observed]))


def registration_distance(frame: TrainingFrame, reg: RegisteredFrame, faces: np.ndarray, skin: int) -> dict:
    """The displaced mesh against the person's cloud points, noisy and (when the frame has them)
    before the noise, metres (the build report's): mean distance of the points to the mesh
    (cloud_*), and of the observed mesh vertices to the points (mesh_*). A skirt's panel between
    the legs is cloud no displacement of the legs reaches: it counts in cloud_*, not in mesh_*."""
    skin_faces = faces[(faces < skin).all(axis=1)]
    mesh = reg.posed[:skin]
    normals = vertex_normals(mesh, skin_faces)
    observed = reg.observed[:skin]
    out = {}
    clouds = {"noisy": frame.truth.meta["person_points"], "clean": frame.clean_cloud}
    for name, points in clouds.items():
        if points is None:
            continue
        out[f"cloud_{name}_m"] = float(cloud_to_mesh(points, mesh, normals).mean())
        out[f"mesh_{name}_m"] = float(mesh_to_cloud(mesh, normals, observed, points).mean())
    return out

"""Robust triangulation of many points at once: RANSAC, weighted DLT, refinement, diagnostics.

Per point: RANSAC over views picks the agreeing detections (skipped where the all-view DLT already
reprojects within half the threshold in every view); confidence-weighted DLT on them
starts Levenberg-Marquardt on the reprojection error; the inlier set is re-evaluated at the
refined point (a view may join or leave) and refined once more when it changed. Points with
fewer than 2 agreeing views are NaN.

Output confidence, in [0, 1] (how far to trust the point, for the fitter's weights):
    c = mean detector confidence of the views used
        * (1 - 0.5 ** (n_used - 1))           2 views 0.5, 3 views 0.75, 4 views 0.875, ...:
                                               two views cannot outvote a wrong detection
        * 1 / (1 + (rms / confidence_error_px) ** 2)   rms: image-pixel reprojection error
                                                       over the views used
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from .dlt import triangulate_dlt
from .options import TriangulationOptions
from .ransac import ransac_views, reprojection_errors
from .refine import refine_points
from .views import Observations, ViewGeometry


@dataclass
class PointEstimates:
    X: np.ndarray            # (M, 3) metres, NaN = missing
    confidence: np.ndarray   # (M,) see the module docstring; 0 where missing
    used: np.ndarray         # (M, V) bool: views the point was triangulated from
    errors_px: np.ndarray    # (M, V) image-pixel reprojection error of every detection (used,
    #                          rejected or of an excluded camera), NaN where none or point missing


def image_errors(geom: ViewGeometry, X: np.ndarray, raw: np.ndarray,
                 views: Optional[np.ndarray] = None) -> np.ndarray:
    """(M, 3) points, (M, V, 2) image-pixel detections -> (M, V) exact errors through each
    camera's full distortion model (cv2.projectPoints); only `views` (bool (V,)) if given."""
    out = np.full(raw.shape[:2], np.nan)
    ok = np.isfinite(X).all(axis=1)
    for v, cam in enumerate(geom.cameras):
        if views is not None and not views[v]:
            continue
        rows = ok & np.isfinite(raw[:, v]).all(axis=1)
        if rows.any():
            p = cam.project(X[rows])
            out[rows, v] = np.linalg.norm(p - raw[rows, v], axis=1)
    return out


def _fit(geom: ViewGeometry, obs: Observations, w: np.ndarray, jac: Optional[np.ndarray],
         iterations: int) -> np.ndarray:
    """Weighted DLT, then LM, with weights w (M, V) (0: view not used)."""
    return refine_points(geom, triangulate_dlt(geom.Rt, geom.normalised(obs.uv), w), obs.uv, w, jac, iterations)


def triangulate_points(geom: ViewGeometry, obs: Observations, options: TriangulationOptions,
                       view_mask: Optional[np.ndarray] = None, refine: bool = True,
                       error_views: Optional[np.ndarray] = None) -> PointEstimates:
    """Triangulate every row of `obs`. view_mask (V,) bool: cameras allowed (default all);
    refine=False stops at the DLT on the inliers; error_views (V,) bool: the views to compute
    errors_px in (default all; the rest NaN)."""
    M, V = obs.conf.shape
    if M == 0:
        return PointEstimates(np.zeros((0, 3)), np.zeros(0), np.zeros((0, V), bool), np.zeros((0, V)))
    tau = options.inlier_threshold_px
    mask = np.ones(V, dtype=bool) if view_mask is None else np.asarray(view_mask, dtype=bool)
    conf = np.nan_to_num(obs.conf, nan=0.0)
    seen = (conf >= max(options.min_confidence, 1e-9)) & np.isfinite(obs.uv).all(-1)
    valid = seen & mask[None, :]
    live = valid.sum(axis=1) >= 2
    if not live.all():                  # rows with < 2 views are missing: spend nothing on them
        out = PointEstimates(np.full((M, 3), np.nan), np.zeros(M), np.zeros((M, V), bool), np.full((M, V), np.nan))
        if live.any():
            sub = triangulate_points(geom, obs.take(live), options, mask, refine, error_views)
            out.X[live], out.confidence[live], out.used[live], out.errors_px[live] = \
                sub.X, sub.confidence, sub.used, sub.errors_px
        # Detections of points that could not be triangulated have no error (NaN) by definition.
        return out
    jac = obs.jac if options.refine_in_image_pixels else None
    iters = options.refine_iterations if refine else 0

    # Shortcut: where the DLT from all views already reprojects within tau / 2 everywhere, all views
    # agree and RANSAC would return them all (the common case on clean data); the rest is searched.
    X = triangulate_dlt(geom.Rt, geom.normalised(obs.uv), conf * valid)
    e = reprojection_errors(geom, X, obs.uv, jac)
    inl = valid.copy()
    # tau / 2: an outlier pulls the all-view point towards itself, so its residual there
    # understates how far it is from the others; at tau / 2 it would also be a RANSAC inlier.
    search = (valid & ~(np.nan_to_num(e, nan=np.inf) < tau / 2)).any(axis=1)
    if search.any():
        _, inl_s = ransac_views(geom, obs.uv[search], valid[search], tau, options.max_hypotheses, options.seed)
        inl[search] = inl_s
        sub = obs.take(search)
        X[search] = triangulate_dlt(geom.Rt, geom.normalised(sub.uv), conf[search] * inl_s)
    X = refine_points(geom, X, obs.uv, conf * inl, jac, iters)
    # The refined point may accept a view the 2-view hypothesis rejected, or drop one: refit those.
    e = reprojection_errors(geom, X, obs.uv, jac)
    inl2 = valid & (np.nan_to_num(e, nan=np.inf) < tau)
    changed = (inl2 != inl).any(axis=1) & (inl2.sum(axis=1) >= 2)
    if changed.any():
        sub = obs.take(changed)
        X[changed] = _fit(geom, sub, conf[changed] * inl2[changed], None if jac is None else jac[changed], iters)
        inl[changed] = inl2[changed]
    few = inl.sum(axis=1) < 2
    X[few] = np.nan
    inl[few] = False
    missing = ~np.isfinite(X).all(axis=1)
    inl[missing] = False

    err = image_errors(geom, X, obs.raw, error_views)
    err[~seen] = np.nan                  # excluded cameras keep their errors: the diagnosis
    # A refit could leave a used view just over the threshold; it stays used (it was agreed on).
    n = inl.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        c_det = np.where(n > 0, (conf * inl).sum(axis=1) / np.maximum(n, 1), 0.0)
        rms = np.sqrt(np.where(inl, np.nan_to_num(err) ** 2, 0.0).sum(axis=1) / np.maximum(n, 1))
    c = c_det * (1 - 0.5 ** np.maximum(n - 1, 0)) / (1 + (rms / options.confidence_error_px) ** 2)
    c[missing] = 0.0
    return PointEstimates(X=X, confidence=c, used=inl, errors_px=err)

"""The two triangulation passes over a sequence's point batch (steps 3, 5 and 6 of triangulate.py).

`body_pass` triangulates the body points and hand wrists and swaps flipped left/right body points
(the camera check runs on its result, so a camera whose detector mirrors the person is not taken
for a bad calibration); `final_pass` swaps mislabelled hands against those wrists and triangulates
every other point.
"""
from __future__ import annotations

import numpy as np

from .batch import PointBatch
from .hand_sides import fix_body_sides, fix_hand_sides, hand_wrist_rows, recheck_hand_sides
from .options import TriangulationOptions
from .robust import PointEstimates, triangulate_points


def _merge(M: int, V: int, parts: list[tuple[np.ndarray, PointEstimates]]) -> PointEstimates:
    """M points' estimates put together from (rows, estimates of those rows) parts; NaN elsewhere."""
    out = PointEstimates(np.full((M, 3), np.nan), np.zeros(M), np.zeros((M, V), bool), np.full((M, V), np.nan))
    for rows, est in parts:
        out.X[rows], out.confidence[rows], out.used[rows], out.errors_px[rows] = \
            est.X, est.confidence, est.used, est.errors_px
    return out


def body_pass(batch: PointBatch, prep, opts: TriangulationOptions, active: np.ndarray,
              body: list[str]) -> PointEstimates:
    """Body points and hand wrists, with flipped body points swapped (recorded in batch.fixes)."""
    geom, obs = prep.geom, batch.obs
    M, V = obs.conf.shape
    body_rows = batch.rows_of(set(body))
    first = np.union1d(body_rows, hand_wrist_rows(batch))
    est = _merge(M, V, [(first, triangulate_points(geom, obs.take(first), opts, active))])
    if opts.fix_body_sides and len(body_rows):
        for whole_only in (True, False):            # whole-body flips first (see hand_sides.py)
            swaps = fix_body_sides(batch, geom, est.X, body, opts.inlier_threshold_px, active, whole_only)
            for (p, v), n in sorted(swaps.items()):
                batch.fixes.setdefault(p, []).append(f"{prep.names[v]}: {n} left/right body pair(s) swapped")
            if swaps:
                est = _merge(M, V, [(first, triangulate_points(geom, obs.take(first), opts, active))])
    return est


def final_pass(batch: PointBatch, prep, opts: TriangulationOptions, active: np.ndarray,
               body: list[str], first: PointEstimates) -> PointEstimates:
    """Hands swapped against the wrists of `first` (body_pass), then every point triangulated."""
    geom, obs = prep.geom, batch.obs
    M, V = obs.conf.shape
    body_rows = batch.rows_of(set(body))
    hand_swaps: list = []
    if opts.fix_hand_sides:
        hand_swaps = fix_hand_sides(batch, geom, first.X, opts.inlier_threshold_px, opts.side_swap_ratio, active)
        for p, v in hand_swaps:
            batch.fixes.setdefault(p, []).append(f"{prep.names[v]}: hands swapped")
    rest = np.setdiff1d(np.arange(M), body_rows)
    est = _merge(M, V, [(body_rows, _take(first, body_rows)),
                         (rest, triangulate_points(geom, obs.take(rest), opts, active))])
    if opts.fix_hand_sides:
        again = recheck_hand_sides(batch, geom, est.X, opts.inlier_threshold_px, opts.side_swap_ratio, active)
        for p, v in again:
            batch.fixes.setdefault(p, []).append(f"{prep.names[v]}: hands swapped (whole-hand check)")
        if again:
            est = _merge(M, V, [(body_rows, _take(first, body_rows)),
                                 (rest, triangulate_points(geom, obs.take(rest), opts, active))])
    return est


def _take(est: PointEstimates, rows: np.ndarray) -> PointEstimates:
    return PointEstimates(est.X[rows], est.confidence[rows], est.used[rows], est.errors_px[rows])

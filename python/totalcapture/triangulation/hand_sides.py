"""Left/right consistency across views: hands called by the wrong side, and flipped body points.

Which conventions are hands, where the wrists are and which body points mirror which all come
from the convention tables (data_schema/conventions: group, `side`, `name`, `mirror`).

Hands: in each view, the left- and right-hand detections' wrists (their median point when the
wrist is missing) are compared with the projections of the person's two reference wrists: the
body's triangulated left_wrist / right_wrist, or, without a body, the hands' own RANSAC
triangulated wrists (most views label them right). The view's hands are swapped when the swapped
assignment's distance is below side_swap_ratio x the kept one and the kept one is over the inlier
threshold (a view that already fits is never touched; nor one where both hands are close). Once
the hands are triangulated, `recheck_hand_sides` compares each view's whole hands with both 3D
hands (same test, median over the hand's points, a quarter of the threshold as the floor).

Body: for every mirror pair (left_knee / right_knee ...) in every view, the two detections are
swapped when each fits the other point's triangulation (error < threshold) and the unswapped pair
did not, and the two points are apart in that view by more than the threshold; a lone detection
moves to its twin the same way. When most of a person's decidable pairs in a view swap, the view
is a whole-body flip and all its pairs are swapped (also the close ones, eyes and ears, whose own
evidence is within the noise). Whole-body flips are decided first, the points triangulated again,
and only then single pairs: with one view flipped and another with only its legs swapped, the
legs are two views against two until the flipped view is fixed.
"""
from __future__ import annotations

import warnings
from functools import lru_cache
from typing import Optional

import numpy as np

from ..keypoints.groups import group_of
from ..keypoints.regressors import list_conventions, load_convention
from .batch import PointBatch
from .views import ViewGeometry


@lru_cache(maxsize=None)
def _table(conv: str) -> Optional[dict]:
    return load_convention(conv) if conv in list_conventions() else None


def _index(conv: str, name: str) -> Optional[int]:
    t = _table(conv)
    if t is None:
        return None
    hit = [k["index"] for k in t["keypoints"] if k["name"] == name]
    return hit[0] if hit else None


@lru_cache(maxsize=None)
def hand_conventions() -> Optional[tuple[str, str]]:
    """(left, right) hand conventions: the 'hands' group tables whose points are all one side."""
    sides = {}
    for c in list_conventions():
        if group_of(c) == "hands":
            s = {k["side"] for k in load_convention(c)["keypoints"]}
            if len(s) == 1:
                sides[s.pop()] = c
    return (sides["left"], sides["right"]) if {"left", "right"} <= set(sides) else None


def mirror_pairs(conv: str) -> np.ndarray:
    """(P, 2) index pairs (i < j) of a convention's mirror twins; empty without a table."""
    t = _table(conv)
    if t is None:
        return np.zeros((0, 2), dtype=np.int64)
    pairs = [(k["index"], k["mirror"]) for k in t["keypoints"] if "mirror" in k and k["index"] < k["mirror"]]
    return np.array(pairs, dtype=np.int64).reshape(-1, 2)


def _swap_rows(batch: PointBatch, ra: np.ndarray, rb: np.ndarray, views: np.ndarray) -> None:
    """Exchange the detections of rows ra and rb in the given views (elementwise triples)."""
    o = batch.obs
    for arr in (o.uv, o.raw, o.conf, o.jac):
        a = arr[ra, views].copy()
        arr[ra, views] = arr[rb, views]
        arr[rb, views] = a


def _valid(batch: PointBatch, rows: np.ndarray, active: np.ndarray) -> np.ndarray:
    o = batch.obs
    return (o.conf[rows] > 0) & np.isfinite(o.uv[rows]).all(-1) & active[None, :]


def fix_body_sides(batch: PointBatch, geom: ViewGeometry, X: np.ndarray, body: list[str],
                   threshold_px: float, active: np.ndarray, whole_only: bool = False) -> dict[tuple[int, int], int]:
    """Swap mirror-pair detections per view where geometry says so. X: (M, 3) triangulated rows
    (at least the body ones). whole_only: only whole-body flips (run it first and triangulate
    again: a flipped view can make a pair 2-against-2 and so mislead the per-pair test).
    Returns {(person, view): swapped pairs}."""
    ri, rj, person = [], [], []
    for g in batch.groups:
        if g.convention in body:
            pr = mirror_pairs(g.convention)
            ri.append(g.rows.start + pr[:, 0])
            rj.append(g.rows.start + pr[:, 1])
            person.append(np.full(len(pr), g.person))
    if not ri:
        return {}
    ri, rj, person = np.concatenate(ri), np.concatenate(rj), np.concatenate(person)
    o = batch.obs
    pi, _ = geom.project(X[ri])
    pj, _ = geom.project(X[rj])
    ui, uj = o.uv[ri], o.uv[rj]
    vi, vj = _valid(batch, ri, active), _valid(batch, rj, active)

    def dist(p, u):
        return np.nan_to_num(np.linalg.norm(p - u, axis=-1), nan=np.inf)

    e_ii, e_jj, e_ij, e_ji, sep = dist(pi, ui), dist(pj, uj), dist(pj, ui), dist(pi, uj), dist(pi, pj)
    apart = np.isfinite(sep) & (sep > threshold_px)
    tau = threshold_px
    both = vi & vj & (e_ij < tau) & (e_ji < tau) & ((e_ii >= tau) | (e_jj >= tau)) & (e_ij + e_ji < e_ii + e_jj)
    lone_i = vi & ~vj & (e_ij < tau) & (e_ii >= tau)
    lone_j = vj & ~vi & (e_ji < tau) & (e_jj >= tau)
    swap = apart & (both | lone_i | lone_j)
    # A whole-body flip in a view: when most of a person's decidable pairs there swap, swap all of
    # them, including the close ones (eyes, ears) whose own evidence is within the noise.
    decidable = apart & np.isfinite(e_ii + e_jj + e_ij + e_ji) | swap
    pairwise = swap.copy()
    swap[:] = False
    for p in np.unique(person):
        sel = person == p
        n_swap, n_dec = pairwise[sel].sum(axis=0), decidable[sel].sum(axis=0)   # per view
        whole = (n_swap >= 3) & (2 * n_swap >= n_dec)
        if whole.any():
            swap[np.ix_(sel, whole)] = (vi | vj)[np.ix_(sel, whole)]
    if not whole_only:
        swap |= pairwise
    q, v = np.nonzero(swap)
    if len(q):
        _swap_rows(batch, ri[q], rj[q], v)
    out: dict[tuple[int, int], int] = {}
    for p, vv in zip(person[q], v):
        out[(int(p), int(vv))] = out.get((int(p), int(vv)), 0) + 1
    return out


def hand_wrist_rows(batch: PointBatch) -> np.ndarray:
    """Rows of the hand groups' wrists (for a reference when there is no body)."""
    hands = hand_conventions()
    rows = []
    if hands:
        for g in batch.groups:
            if g.convention in hands:
                w = _index(g.convention, "wrist")
                if w is not None:
                    rows.append(g.rows.start + w)
    return np.array(rows, dtype=np.int64)


def _groups_by_person(batch: PointBatch) -> dict[int, dict[str, object]]:
    """person -> convention -> its group of rows in the batch."""
    per: dict[int, dict[str, object]] = {}
    for g in batch.groups:
        per.setdefault(g.person, {})[g.convention] = g
    return per


def fix_hand_sides(batch: PointBatch, geom: ViewGeometry, X: np.ndarray, threshold_px: float,
                   ratio: float, active: np.ndarray) -> list[tuple[int, int]]:
    """Swap a view's left/right hand detections where they fit the other wrist. X: (M, 3) with
    at least the body rows and the hand wrist rows triangulated. Returns [(person, view)]."""
    hands = hand_conventions()
    if not hands:
        return []
    per = _groups_by_person(batch)
    P_list, refs, groups = [], [], []
    o = batch.obs
    for p, gs in per.items():
        if hands[0] not in gs or hands[1] not in gs:
            continue
        ref = None
        for c, g in gs.items():                     # the body's wrists first
            li, ri = _index(c, "left_wrist"), _index(c, "right_wrist")
            if li is not None and ri is not None:
                xl, xr = X[g.rows.start + li], X[g.rows.start + ri]
                if np.isfinite(xl).all() and np.isfinite(xr).all():
                    ref = (xl, xr)
                    break
        gl, gr = gs[hands[0]], gs[hands[1]]
        wl, wr = _index(hands[0], "wrist"), _index(hands[1], "wrist")
        if ref is None and wl is not None and wr is not None:
            xl, xr = X[gl.rows.start + wl], X[gr.rows.start + wr]
            if np.isfinite(xl).all() and np.isfinite(xr).all():
                ref = (xl, xr)
        if ref is None:
            continue

        P_list.append(p)
        refs.append(ref)
        groups.append((gl, gr))
    if not P_list:
        return []
    ref = np.array(refs)                                           # (P, 2, 3)
    proj, _ = geom.project(ref)                                    # (P, 2, V, 2)

    def anchors(starts: np.ndarray, conv: str) -> np.ndarray:
        """(P, V, 2): each hand's wrist detection, or its median point where the wrist is missing."""
        rows = starts[:, None] + np.arange(batch_sizes[conv])[None, :]
        uv = np.where((o.conf[rows] > 0)[..., None], o.uv[rows], np.nan)      # (P, N, V, 2)
        w = _index(conv, "wrist")
        a = uv[:, w] if w is not None else np.full(uv[:, 0].shape, np.nan)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)          # views without the hand
            med = np.nanmedian(uv, axis=1)
        return np.where(np.isfinite(a).all(-1, keepdims=True), a, med)

    batch_sizes = {c: groups[0][i].rows.stop - groups[0][i].rows.start for i, c in enumerate(hands)}
    hl = anchors(np.array([gl.rows.start for gl, _ in groups]), hands[0])
    hr = anchors(np.array([gr.rows.start for _, gr in groups]), hands[1])

    def d(a, b):
        return np.linalg.norm(a - b, axis=-1)                      # NaN where either is missing

    dLL, dLR = d(hl, proj[:, 0]), d(hl, proj[:, 1])
    dRR, dRL = d(hr, proj[:, 1]), d(hr, proj[:, 0])
    keep = np.nansum(np.stack([dLL, dRR]), axis=0)
    swap = np.nansum(np.stack([dLR, dRL]), axis=0)
    n_keep = np.isfinite(np.stack([dLL, dRR])).sum(0)
    n_swap = np.isfinite(np.stack([dLR, dRL])).sum(0)
    do = (n_keep > 0) & (n_keep == n_swap) & (keep > threshold_px * n_keep) & (swap < ratio * keep) & active[None, :]
    out = []
    for k, v in zip(*np.nonzero(do)):
        gl, gr = groups[k]
        ra = np.arange(gl.rows.start, gl.rows.stop)
        rb = np.arange(gr.rows.start, gr.rows.stop)
        _swap_rows(batch, ra, rb, np.full(len(ra), v))
        out.append((int(P_list[k]), int(v)))
    return out


def recheck_hand_sides(batch: PointBatch, geom: ViewGeometry, X: np.ndarray, threshold_px: float,
                       ratio: float, active: np.ndarray) -> list[tuple[int, int]]:
    """Second look with whole hands: after the hands are triangulated, swap a view's hands when
    its detections fit the other hand's 3D points clearly better (median over the hand's points:
    swapped < ratio x kept, and kept > threshold / 4). Catches the views the wrist test left
    alone because the two hands nearly overlap there; the same detector on both sides of the
    comparison makes a smaller margin safe than for wrist-against-body-wrist."""
    hands = hand_conventions()
    if not hands:
        return []
    per = _groups_by_person(batch)
    pairs = [(p, gs[hands[0]], gs[hands[1]]) for p, gs in per.items() if hands[0] in gs and hands[1] in gs]
    if not pairs:
        return []
    o = batch.obs
    rl = np.array([np.arange(gl.rows.start, gl.rows.stop) for _, gl, _ in pairs])    # (P, N)
    rr = np.array([np.arange(gr.rows.start, gr.rows.stop) for _, _, gr in pairs])
    pl, _ = geom.project(X[rl])                                                      # (P, N, V, 2)
    pr, _ = geom.project(X[rr])
    ul = np.where((o.conf[rl] > 0)[..., None], o.uv[rl], np.nan)
    ur = np.where((o.conf[rr] > 0)[..., None], o.uv[rr], np.nan)

    def med(a, b):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)       # views without the hand
            return np.nanmedian(np.linalg.norm(a - b, axis=-1), axis=1)                # (P, V)

    e = np.stack([med(ul, pl), med(ur, pr)])                       # kept
    s = np.stack([med(ul, pr), med(ur, pl)])                       # swapped
    ok = np.isfinite(e) & np.isfinite(s)
    n = ok.sum(0)
    with np.errstate(invalid="ignore", divide="ignore"):
        keep = np.where(ok, e, 0).sum(0) / n
        swap = np.where(ok, s, 0).sum(0) / n
    do = (n > 0) & (keep > threshold_px / 4) & (swap < ratio * keep) & active[None, :]
    out = []
    for k, v in zip(*np.nonzero(do)):
        p, gl, gr = pairs[k]
        ra, rb = rl[k], rr[k]
        _swap_rows(batch, ra, rb, np.full(len(ra), v))
        out.append((int(p), int(v)))
    return out

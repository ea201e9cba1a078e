"""Which detections are the same person: across views in a frame, and across frames.

Across views (per frame):
  * source ids (off by default: 2D trackers' ids are per video): when `use_source_ids` is set
    and every detection of the frame has an id, the detections sharing an id are one person (ids
    from a multi-view tracker); a view listing one id twice, or an id group whose views' rays do
    not meet (affinity below association_min_affinity), falls back to geometry.
  * one detection per view: all of them are one person (RANSAC per keypoint copes with a view
    that is wrong); this keeps a badly calibrated camera's detections in for the camera check.
  * otherwise geometry: the affinity of detections i (view a) and j (view b) is the mean, over
    the body keypoints both have, of max(0, 1 - d / association_ray_distance_m), d the distance
    between the two keypoint rays (closest points in front of both cameras, else no match).
    Detections are merged greedily, strongest pair first (agglomerative, like Kruskal), into
    groups of at most one detection per view; two groups merge only when the mean affinity over
    all their cross pairs that share keypoints is >= association_min_affinity, so every view
    must agree with every other one (the cycle-consistency check: A~B and B~C but A!~C fails).
    Groups seen by a single view cannot be triangulated and are dropped.
Across frames (`assign_identities`): with source ids the id is the person's; otherwise a person
takes the id of the nearest track within track_max_distance_m, the distance being between the
centroids of the body keypoints both have (Hungarian matching against tracks seen in the last
track_max_gap_frames frames), else a new id, numbered in order of first appearance.
"""
from __future__ import annotations

from typing import Optional, Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment

from ..keypoints.groups import group_of
from .batch import Detection, PersonRef, PreparedSequence
from .options import TriangulationOptions
from .views import ViewGeometry


def _body_points(dets: Sequence[Detection], conventions: Sequence[str], sizes: dict[str, int]):
    """Stack the body keypoints of detections: uv (P, L, 2) and ok (P, L)."""
    L = sum(sizes[c] for c in conventions)
    uv = np.full((len(dets), L, 2), np.nan)
    for p, d in enumerate(dets):
        s = 0
        for c in conventions:
            n = sizes[c]
            if c in d.uv:
                uv[p, s:s + n] = np.where((d.conf[c] > 0)[:, None], d.uv[c], np.nan)
            s += n
    return uv, np.isfinite(uv).all(-1)


def ray_affinity(geom: ViewGeometry, views: np.ndarray, uv: np.ndarray, ok: np.ndarray,
                 max_distance_m: float, min_common: int) -> np.ndarray:
    """(N, N) affinities in [0, 1] between N detections (view of each: `views`, keypoints uv
    (N, L, 2) ideal pixels, ok (N, L)); NaN on the diagonal blocks of one view and where two
    detections share fewer than min_common keypoints (unknown, not a disagreement)."""
    N, L = ok.shape
    D = np.zeros((N, L, 3))
    for v in np.unique(views):
        sel = views == v
        D[sel] = geom.rays(np.nan_to_num(uv[sel].reshape(-1, 2)), int(v)).reshape(-1, L, 3)
    C = geom.centres[views]
    w = (C[None, :, :] - C[:, None, :])[:, :, None, :]             # (N, N, 1, 3): centre b - centre a
    da, db = D[:, None], D[None, :]
    n = np.cross(da, db)                                           # (N, N, L, 3)
    nn = (n ** 2).sum(-1)
    par = nn < 1e-12
    nn = np.where(par, 1.0, nn)
    # Closest points C_a + s d_a and C_b + t d_b (Cramer on the 2x2 normal equations).
    s = (np.cross(w, db) * n).sum(-1) / nn
    t = (np.cross(w, da) * n).sum(-1) / nn
    dist = np.abs((w * n).sum(-1)) / np.sqrt(nn)
    dist = np.where(par | (s <= 0) | (t <= 0), np.inf, dist)
    both = ok[:, None, :] & ok[None, :, :]
    score = np.where(both, np.clip(1 - dist / max_distance_m, 0, None), 0.0)
    count = both.sum(-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        aff = score.sum(-1) / count
    aff = np.where(count >= min_common, aff, np.nan)
    aff[views[:, None] == views[None, :]] = np.nan
    return aff


def _by_ids(views: list[list[Detection]], active: np.ndarray) -> Optional[list[tuple[dict[int, int], int]]]:
    groups: dict[int, dict[int, int]] = {}
    for v, dets in enumerate(views):
        if not active[v]:
            continue
        for i, d in enumerate(dets):
            g = groups.setdefault(d.id, {})
            if v in g:
                return None                      # an id twice in one view: not usable
            g[v] = i
    return [(groups[k], k) for k in sorted(groups)]


def _consistent(geom: ViewGeometry, views: list[list[Detection]], group: dict[int, int], body: Sequence[str],
                sizes: dict[str, int], options: TriangulationOptions) -> bool:
    """Do the detections of one source-id group look like one person (every pair of views that
    shares keypoints at association_min_affinity or more)?"""
    nodes = sorted(group.items())
    uv, ok = _body_points([views[v][i] for v, i in nodes], body, sizes)
    A = ray_affinity(geom, np.array([v for v, _ in nodes]), uv, ok, options.association_ray_distance_m,
                     options.association_min_common)
    vals = A[np.triu_indices(len(nodes), 1)]
    return bool(np.all(~np.isfinite(vals) | (vals >= options.association_min_affinity)))


def associate_frame(geom: ViewGeometry, views: list[list[Detection]], body: Sequence[str],
                    sizes: dict[str, int], options: TriangulationOptions,
                    active: np.ndarray) -> list[tuple[dict[int, int], Optional[int]]]:
    """Groups of one frame: [(view -> detection index, source id or None)], >= 2 views each."""
    live = [v for v in range(len(views)) if active[v] and views[v]]
    all_dets = [d for v in live for d in views[v]]
    if options.use_source_ids and all_dets and all(d.id is not None for d in all_dets):
        groups = _by_ids(views, active)
        if groups is not None:
            groups = [(g, k) for g, k in groups if len(g) >= 2]
            if all(_consistent(geom, views, g, body, sizes, options) for g, _ in groups):
                return groups
    if all(len(views[v]) == 1 for v in live):
        return [({v: 0 for v in live}, None)] if len(live) >= 2 else []
    nodes = [(v, i) for v in live for i in range(len(views[v]))]
    uv, ok = _body_points([views[v][i] for v, i in nodes], body, sizes)
    A = ray_affinity(geom, np.array([v for v, _ in nodes]), uv, ok, options.association_ray_distance_m,
                     options.association_min_common)
    cluster = list(range(len(nodes)))                  # node -> cluster id
    members = {k: [k] for k in range(len(nodes))}
    iu = np.triu_indices(len(nodes), 1)
    vals = A[iu]
    order = np.argsort(-np.nan_to_num(vals, nan=-1.0), kind="stable")
    for e in order:
        if not vals[e] >= options.association_min_affinity:
            break
        ca, cb = cluster[iu[0][e]], cluster[iu[1][e]]
        if ca == cb:
            continue
        if {nodes[k][0] for k in members[ca]} & {nodes[k][0] for k in members[cb]}:
            continue                                   # one detection per view
        cross = A[np.ix_(members[ca], members[cb])]
        if not np.nanmean(cross) >= options.association_min_affinity:
            continue
        members[ca] += members.pop(cb)
        for k in members[ca]:
            cluster[k] = ca
    out = []
    for ms in members.values():
        if len(ms) >= 2:
            out.append(({nodes[k][0]: nodes[k][1] for k in ms}, None))
    out.sort(key=lambda g: (-len(g[0]), sorted(g[0].items())))
    return out


def body_conventions(prep: PreparedSequence) -> list[str]:
    """Conventions used for association and the camera check: the body ones with a table (not
    hands, face or conventions unknown to data_schema/conventions); all if there are none."""
    body = [c for c in sorted(prep.sizes) if c in prep.known and group_of(c) == "body"]
    return body or sorted(prep.sizes)


def associate_sequence(prep: PreparedSequence, options: TriangulationOptions,
                       active: np.ndarray) -> list[PersonRef]:
    """Every frame's groups, in frame order."""
    body = body_conventions(prep)
    out = []
    for f in sorted(prep.frames):
        for sources, sid in associate_frame(prep.geom, prep.frames[f], body, prep.sizes, options, active):
            out.append(PersonRef(f, sources, sid))
    return out


def track_distance(a: np.ndarray, b: np.ndarray, min_common: int = 3) -> float:
    """Distance between two people given as body keypoints (L, 3) with NaN rows: between the
    centroids of the keypoints both have (a centroid of whatever was triangulated jumps when the
    visible subset changes: 0.65 m in Pose2Sim's demo when a person's legs come and go); inf
    with fewer than min_common shared."""
    ok = np.isfinite(a).all(axis=1) & np.isfinite(b).all(axis=1)
    if ok.sum() < min_common:
        return float("inf")
    return float(np.linalg.norm(a[ok].mean(axis=0) - b[ok].mean(axis=0)))


def assign_identities(frames: Sequence[int], keypoints: Sequence[np.ndarray],
                      source_ids: Sequence[Optional[int]], options: TriangulationOptions) -> list[int]:
    """Person ids for persons given in frame order (frame, body keypoints (L, 3) with NaN rows,
    source id or None).

    Source ids are kept as the identity; the others are tracked: Hungarian matching on
    `track_distance` to the tracks seen in the last track_max_gap_frames frames, accepted within
    track_max_distance_m. A track remembers each keypoint's last position, so a keypoint missing
    in one frame still counts in the next. New ids are numbered in the order people first
    appear in the frames given, after the largest source id: a caller triangulating a sub-range
    of frames may number the same people differently."""
    ids = [-1] * len(frames)
    next_id = 1 + max([s for s in source_ids if s is not None], default=-1)
    tracks: dict[int, tuple[int, np.ndarray]] = {}     # id -> (last frame, last known keypoints)
    i = 0
    while i < len(frames):
        f = frames[i]
        j = i
        while j < len(frames) and frames[j] == f:
            j += 1
        todo = []
        for k in range(i, j):
            if source_ids[k] is not None:
                ids[k] = int(source_ids[k])
            else:
                todo.append(k)
        alive = [t for t, (lf, _) in tracks.items()
                 if f - lf <= options.track_max_gap_frames and t not in ids[i:j]]
        if todo and alive:
            C = np.array([[track_distance(keypoints[k], tracks[t][1], options.association_min_common)
                           for t in alive] for k in todo])
            C = np.where(np.isfinite(C), C, 1e9)
            rows, cols = linear_sum_assignment(C)
            for r, c in zip(rows, cols):
                if C[r, c] <= options.track_max_distance_m:
                    ids[todo[r]] = alive[c]
        for k in todo:
            if ids[k] < 0:
                ids[k] = next_id
                next_id += 1
        for k in range(i, j):
            X = np.asarray(keypoints[k], float)
            if ids[k] in tracks and tracks[ids[k]][1].shape == X.shape:
                X = np.where(np.isfinite(X).all(axis=1, keepdims=True), X, tracks[ids[k]][1])
            tracks[ids[k]] = (f, X)
        i = j
    return ids

"""Camera faults: find cameras whose calibration disagrees with the others over a sequence.

Each camera c is judged leave-one-out, so a wrong camera cannot pull the points towards itself:
  1. people of the *other* cameras: the sequence's association with c's detections taken out;
     groups left with >= 2 views are triangulated (RANSAC, DLT) from the other cameras only;
  2. c's detections are matched to those people by reprojection distance (Hungarian on the
     median image distance over the body keypoints both have) within a loose gate,
     camera_check_match_fraction x the image diagonal. A camera a few degrees off is 50-300 px
     off, so its detections usually matched no one in the tight ray association (and used to go
     unjudged); here they are matched and judged all the same;
  3. from the matched keypoints: the median image-pixel error, and the rotation of c that best
     maps the points onto its detections (`rotation_fit`: Gauss-Newton on the three angles,
     residuals weighted by their covariance, Cauchy-robust). The rotation is the scale-free
     figure: a 5 degree roll about the optical axis moves a subject near the image centre by
     only 20-40 px, no more than a noisy rig's errors, but it is a 5 degree rotation all the
     same, while sound cameras fit within 0.4-1.8 degrees (Pose2Sim's demo).
A camera is a fault when any of:
  * its median error exceeds camera_max_median_px and camera_max_ratio x the others' median;
  * its rotation exceeds camera_max_rotation_deg (only with >= 4 active cameras, see below);
  * in more than camera_max_unmatched of the frames where the others see someone inside its
    image, none of its detections matched anyone (a calibration off by far more).
With >= 4 active cameras a fault must be confirmed against the other cameras without one more
camera each (leave-two-out; subsets that keep under a quarter of the points are no evidence): a
bad camera among the others bends their points, and a camera opposite it sees that as its own
rotation, but only the bad camera disagrees with every subset. Of several confirmed faults the
one without which the rest agree best (lowest median of their leave-one-out medians) is
excluded, and the rest are judged again without it, until none is a fault or two cameras are
left. With 3 active cameras rotations are not judged (two cameras are too weak a reference:
caliscope's webcams disagree by 3-6 degrees of roll against single pairs).

A camera with fewer than camera_check_min_points matched keypoints is not judged by its error or
rotation and is listed in `unjudged` with the reason (TriangulationResult.warnings repeats it for
the pipeline to print). Long sequences are subsampled to camera_check_max_frames evenly spread
frames; only body points are used when there are any.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Optional, Sequence, Union

import cv2
import numpy as np
from scipy.optimize import linear_sum_assignment

from ..cameras.camera import Camera
from ..cameras.detections import DetectionSequence
from .associate import associate_sequence, body_conventions
from .batch import PersonRef, PointBatch, PreparedSequence, build_batch, prepare
from .options import TriangulationOptions
from .passes import body_pass
from .robust import triangulate_points
from .views import Observations


@dataclass
class CameraCheck:
    median_px: dict[str, float]                   # camera -> leave-one-out median error (px), NaN if unjudged
    points: dict[str, int]                        # camera -> matched keypoints the figures are over
    excluded: list[tuple[str, str]] = field(default_factory=list)   # (camera, reason), in order
    unjudged: dict[str, str] = field(default_factory=dict)          # camera -> why it could not be judged
    rotation_deg: dict[str, float] = field(default_factory=dict)    # camera -> robust leave-one-out rotation
    unmatched: dict[str, float] = field(default_factory=dict)       # camera -> fraction of frames matching no one

    @property
    def excluded_names(self) -> list[str]:
        return [n for n, _ in self.excluded]

    def warnings(self) -> list[str]:
        """One line per camera that could not be judged (the check says nothing about it)."""
        return [f"camera check: {n} not judged: {why}" for n, why in self.unjudged.items()]


def _check_frames(frames: Sequence[int], max_frames: int) -> set:
    frames = sorted(frames)
    if len(frames) > max_frames:
        return {frames[int(i)] for i in np.linspace(0, len(frames) - 1, max_frames).round()}
    return set(frames)


def _body_observations(prep: PreparedSequence, batch: PointBatch, keep: set, body: Sequence[str]):
    """The persons of the frames `keep` and their body keypoints (conventions `body`,
    concatenated: L rows each), as the batch has them (left/right fixes applied)."""
    L = sum(prep.sizes[b] for b in body)
    V = len(prep.names)
    idx = [i for i, p in enumerate(batch.persons) if p.frame in keep]
    where = {i: k for k, i in enumerate(idx)}
    take = np.full(L * len(idx), -1, dtype=np.int64)
    offset = {}
    s = 0
    for b in body:
        offset[b] = s
        s += prep.sizes[b]
    for g in batch.groups:
        if g.person in where and g.convention in offset:
            k = where[g.person] * L + offset[g.convention]
            take[k:k + prep.sizes[g.convention]] = np.arange(g.rows.start, g.rows.stop)
    src = batch.obs
    ok = take >= 0
    uv = np.full((len(take), V, 2), np.nan)
    raw = np.full((len(take), V, 2), np.nan)
    conf = np.zeros((len(take), V))
    jac = np.tile(np.eye(2), (len(take), V, 1, 1))
    uv[ok], raw[ok], conf[ok], jac[ok] = src.uv[take[ok]], src.raw[take[ok]], src.conf[take[ok]], src.jac[take[ok]]
    return [batch.persons[i] for i in idx], Observations(uv, raw, conf, jac)


def _pixel_jacobians(K: np.ndarray, Xc: np.ndarray) -> np.ndarray:
    """d ideal pixel / d camera-frame point: (..., 2, 3) for camera-frame points Xc (..., 3),
    K (..., 3, 3) broadcasting."""
    x, y, z = Xc[..., 0], Xc[..., 1], Xc[..., 2]
    zi = 1.0 / z
    dpi = np.zeros(Xc.shape[:-1] + (2, 3))
    dpi[..., 0, 0] = zi
    dpi[..., 1, 1] = zi
    dpi[..., 0, 2] = -x * zi * zi
    dpi[..., 1, 2] = -y * zi * zi
    return K[..., :2, :2] @ dpi


def rotation_fit(geom, c: int, X: np.ndarray, used: np.ndarray, uv: np.ndarray, scale_px: float,
                 iterations: int = 8) -> np.ndarray:
    """The small rotation w (3,) of camera c (in its frame: R' = exp([w]) R) that best maps the
    points X (n, 3), triangulated from the views `used` (n, V), onto its detections uv (n, 2)
    (ideal pixels). Each residual is weighted by the inverse of its covariance: c's detection
    noise plus the point's uncertainty from the views it was triangulated from, projected into
    c (unit pixel noise everywhere), so points only two nearly opposite cameras fix (deep along
    their baseline) do not fake a rotation. Robust: Cauchy weights on the Mahalanobis residual,
    their scale shrinking from the median towards scale_px."""
    K, R, t = geom.K[c], geom.R[c], geom.t[c]
    Xv = geom.to_camera(X)                                            # (n, V, 3)
    Jv = _pixel_jacobians(geom.K[None], Xv) @ geom.R[None]           # (n, V, 2, 3) d pixel / d X
    A = np.einsum("nvji,nvjk,nv->nik", Jv, Jv, used.astype(float)) + 1e-12 * np.eye(3)
    Ainv = np.linalg.inv(A)
    Xc0 = X @ R.T + t
    w = np.zeros(3)
    rw = np.ones(len(X))
    for it in range(iterations):
        Rw, _ = cv2.Rodrigues(w)
        Xc = Xc0 @ Rw.T
        Jc = _pixel_jacobians(K, Xc)                                  # (n, 2, 3) d pixel / d Xc
        JX = Jc @ (Rw @ R)                                             # d pixel / d X
        S = JX @ Ainv @ JX.transpose(0, 2, 1) + np.eye(2)
        W = np.linalg.inv(S)
        proj = (Xc[:, :2] / Xc[:, 2:3]) @ K[:2, :2].T + K[:2, 2]
        r = uv - proj                                                  # (n, 2)
        # d proj / d w for Xc' = exp([dw]) Xc: -Jc [Xc]x
        cx = np.zeros((len(X), 3, 3))
        cx[:, 0, 1], cx[:, 0, 2], cx[:, 1, 2] = -Xc[:, 2], Xc[:, 1], -Xc[:, 0]
        cx[:, 1, 0], cx[:, 2, 0], cx[:, 2, 1] = Xc[:, 2], -Xc[:, 1], Xc[:, 0]
        Jw = -Jc @ cx                                                  # (n, 2, 3)
        d2 = np.einsum("ni,nij,nj->n", r, W, r)
        d = np.sqrt(d2)
        s = max(scale_px, float(np.median(d)) * 0.7 ** it)
        rw = 1.0 / (1.0 + (d / s) ** 2)
        JtW = Jw.transpose(0, 2, 1) @ W                                # (n, 3, 2)
        H = np.einsum("n,nij,njk->ik", rw, JtW, Jw)
        g = np.einsum("n,nij,nj->i", rw, JtW, r)
        dw = np.linalg.solve(H + 1e-9 * np.eye(3), g)
        Rn = cv2.Rodrigues(dw)[0] @ Rw
        w = cv2.Rodrigues(Rn)[0].ravel()
        if np.linalg.norm(dw) < 1e-7:
            break
    return w


def _judge(prep: PreparedSequence, persons: list[PersonRef], obs: Observations, body: Sequence[str], c: int,
           others: np.ndarray, options: TriangulationOptions):
    """Figures of camera c against people triangulated from the cameras `others` (bool (V,)):
    (median px, matched keypoints, rotation deg, fraction of frames with no match)."""
    geom = prep.geom
    cam = geom.cameras[c]
    others = others.copy()
    others[c] = False
    nan = (float("nan"), 0, float("nan"), float("nan"))
    if others.sum() < 2:
        return nan
    # People of the other cameras: the association's groups without camera c.
    keep = [i for i, p in enumerate(persons) if sum(1 for v in p.sources if others[v]) >= 2]
    if not keep:
        return nan
    L = sum(prep.sizes[b] for b in body)
    rows = (np.asarray(keep)[:, None] * L + np.arange(L)).ravel()
    est = triangulate_points(geom, obs.take(rows), options, others, refine=False,
                             error_views=np.zeros(len(geom), bool))
    X = {i: est.X[k * L:(k + 1) * L] for k, i in enumerate(keep)}
    used = {i: est.used[k * L:(k + 1) * L] for k, i in enumerate(keep)}
    all_of_frame: dict[int, list[int]] = {}
    for i, p in enumerate(persons):
        all_of_frame.setdefault(p.frame, []).append(i)
    by_frame: dict[int, list[int]] = {}
    for i in keep:
        by_frame.setdefault(persons[i].frame, []).append(i)
    diag = float(np.hypot(*cam.size))
    gate = options.camera_check_match_fraction * diag
    errs, PX, PU, PO = [], [], [], []
    frames_seen = frames_unmatched = 0
    L_of = [prep.sizes[b] for b in body]
    for f, ids in by_frame.items():
        dets = prep.frames[f][c]
        if not dets:
            continue
        W, H = cam.size
        proj = []
        for i in ids:
            Xi = X[i]
            uv = np.full((len(Xi), 2), np.nan)
            ok = np.isfinite(Xi).all(axis=1)
            if ok.any():
                Xc = Xi[ok] @ cam.R.T + cam.t
                front = Xc[:, 2] > 1e-6
                u = np.full((ok.sum(), 2), np.nan)
                if front.any():
                    u[front] = cam.project(Xi[ok][front])
                uv[ok] = u
            proj.append(uv)
        # Does camera c see anyone of these (a projected body mostly inside its image)?
        inside = [np.nanmean(((u[:, 0] >= 0) & (u[:, 0] < W) & (u[:, 1] >= 0) & (u[:, 1] < H))[np.isfinite(u[:, 0])])
                  if np.isfinite(u[:, 0]).sum() >= options.association_min_common else 0.0 for u in proj]
        raws, ideal = [], []
        for d in dets:
            raws.append(np.concatenate([np.where((d.conf[b] > 0)[:, None], d.raw[b], np.nan) if b in d.raw
                                        else np.full((n, 2), np.nan) for b, n in zip(body, L_of)]))
            ideal.append(np.concatenate([np.where((d.conf[b] > 0)[:, None], d.uv[b], np.nan) if b in d.uv
                                         else np.full((n, 2), np.nan) for b, n in zip(body, L_of)]))
        for i in all_of_frame.get(f, []):                 # as associated (with left/right fixes)
            d = persons[i].sources.get(c)
            if d is not None:
                rows = slice(i * L, (i + 1) * L)
                seen = obs.conf[rows, c] > 0
                raws[d] = np.where(seen[:, None], obs.raw[rows, c], np.nan)
                ideal[d] = np.where(seen[:, None], obs.uv[rows, c], np.nan)
        C = np.full((len(raws), len(proj)), np.inf)
        for a, r in enumerate(raws):
            for b, u in enumerate(proj):
                e = np.linalg.norm(r - u, axis=1)
                e = e[np.isfinite(e)]
                if len(e) >= options.association_min_common:
                    C[a, b] = np.median(e)
        expect = any(x >= 0.5 for x in inside) and any(np.isfinite(r[:, 0]).sum() >= options.association_min_common
                                                      for r in raws)
        Cf = np.where(np.isfinite(C), C, 1e12)
        ra, cb = linear_sum_assignment(Cf)
        matched = False
        for a, b in zip(ra, cb):
            if C[a, b] > gate:
                continue
            matched = True
            r, u = raws[a], proj[b]
            ok = np.isfinite(r).all(axis=1) & np.isfinite(u).all(axis=1)
            errs.append(np.linalg.norm(r[ok] - u[ok], axis=1))
            uvd = ideal[a][ok]
            PX.append(X[ids[b]][ok])
            PU.append(used[ids[b]][ok])
            PO.append(uvd)
        if expect:
            frames_seen += 1
            frames_unmatched += not matched
    unmatched = frames_unmatched / frames_seen if frames_seen else float("nan")
    e = np.concatenate(errs) if errs else np.zeros(0)
    if not len(e):
        return float("nan"), 0, float("nan"), unmatched
    med = float(np.median(e))
    Xm, Um, Om = np.concatenate(PX), np.concatenate(PU), np.concatenate(PO)
    good = np.isfinite(Om).all(axis=1) & (Um.sum(axis=1) >= 2)
    rot = float("nan")
    if good.sum() >= 3:
        w = rotation_fit(geom, c, Xm[good], Um[good], Om[good], 3.0)
        rot = float(np.degrees(np.linalg.norm(w)))
    return med, len(e), rot, unmatched


def check_cameras_prepared(prep: PreparedSequence, batch: PointBatch, options: TriangulationOptions,
                           active: Optional[np.ndarray] = None,
                           conventions: Optional[Sequence[str]] = None) -> CameraCheck:
    """The check on an associated batch (see the module docstring; left/right fixes already in
    the batch are kept), over the points of `conventions` (default all)."""
    names = prep.names
    V = len(names)
    active = np.ones(V, dtype=bool) if active is None else np.array(active, dtype=bool)
    body = list(conventions) if conventions is not None else sorted(prep.sizes)
    keep = _check_frames([p.frame for p in batch.persons], options.camera_check_max_frames)
    persons, obs = _body_observations(prep, batch, keep, body)
    excluded: list[tuple[str, str]] = []
    med = np.full(V, np.nan)
    cnt = np.zeros(V, dtype=int)
    rot = np.full(V, np.nan)
    unm = np.full(V, np.nan)
    cache: dict = {}

    def judge(c, others):
        key = (int(c), tuple(np.flatnonzero(others & (np.arange(V) != c))))
        if key not in cache:
            cache[key] = _judge(prep, persons, obs, body, c, others, options)
        return cache[key]

    def faults_of(c, fig, rest_med, rotation):
        """(badness, reason) of camera c's figures (med, cnt, rot, unm), or None."""
        m, n, r, u = fig
        out = []
        if n >= options.camera_check_min_points and np.isfinite(m):
            lim = max(options.camera_max_median_px, options.camera_max_ratio * rest_med)
            if m > lim:
                out.append((m / lim, f"median reprojection error {m:.1f} px over {n} detections > "
                                     f"{options.camera_max_median_px:g} px and > {options.camera_max_ratio:g} x "
                                     f"the other cameras' {rest_med:.1f} px"))
            if rotation and r > options.camera_max_rotation_deg:
                out.append((r / options.camera_max_rotation_deg,
                            f"rotated by {r:.1f} degrees against the other cameras (> "
                            f"{options.camera_max_rotation_deg:g}; robust fit over {n} detections), median "
                            f"reprojection error {m:.1f} px"))
        if u > options.camera_max_unmatched:
            out.append((u / options.camera_max_unmatched,
                        f"its detections matched no one the other cameras see in {100 * u:.0f}% of the frames "
                        f"(> {100 * options.camera_max_unmatched:.0f}%)"))
        return max(out) if out else None

    kept: dict[int, tuple] = {}                           # excluded camera -> its figures then
    while True:
        med[:], cnt[:], rot[:], unm[:] = np.nan, 0, np.nan, np.nan
        for c in np.flatnonzero(active):
            med[c], cnt[c], rot[c], unm[c] = judge(c, active)
        if active.sum() <= 2:
            break
        confirm = active.sum() >= 4
        judged = active & (cnt >= options.camera_check_min_points) & np.isfinite(med)
        faults = []                                        # (rank, camera, reason)
        for c in np.flatnonzero(active):
            rest = judged & (np.arange(V) != c)
            rest_med = float(np.median(med[rest])) if rest.any() else 0.0
            fault = faults_of(c, (med[c], cnt[c], rot[c], unm[c]), rest_med, rotation=confirm)
            if fault is None:
                continue
            why = fault[1] + " (leave-one-out)"
            if confirm:
                # Confirm against the others without one more camera each: a bad camera among the
                # others bends their points (towards itself where RANSAC keeps it), and a camera
                # opposite it sees that as its own rotation. A fault disagrees with all of them.
                # Subsets that leave few points (two cameras that see little in common) are no
                # evidence either way.
                for b in np.flatnonzero(active):
                    sub = active.copy()
                    sub[[b, c]] = False
                    if b == c or sub.sum() < 2:
                        continue
                    fig = judge(c, sub)
                    if (fig[1] < max(options.camera_check_min_points, 0.25 * cnt[c])
                            and not fig[3] > options.camera_max_unmatched):
                        continue
                    f2 = faults_of(c, fig, rest_med, rotation=True)
                    if f2 is None:
                        fault = None
                        break
                    why += f"; without {names[b]} too: {f2[1]}"
                if fault is None:
                    continue
            faults.append((c, why))
        if not faults:
            break
        # Of several faults, the one without which the rest agree best goes first (a bad camera
        # spoils the figures of the others too, of a camera near it most); the rest are judged
        # again without it.
        def rest_after(c):
            sub = active.copy()
            sub[c] = False
            figs = [judge(b, sub) for b in np.flatnonzero(sub)] if sub.sum() >= 3 else []
            m = [f[0] for f in figs if f[1] >= options.camera_check_min_points and np.isfinite(f[0])]
            return float(np.median(m)) if m else 0.0
        worst, why = min(faults, key=lambda f: rest_after(f[0])) if len(faults) > 1 else faults[0]
        excluded.append((names[worst], why))
        kept[worst] = (med[worst], cnt[worst], rot[worst], unm[worst])
        active[worst] = False
    for c, fig in kept.items():
        med[c], cnt[c], rot[c], unm[c] = fig
    unjudged = {}
    for c in range(V):
        if names[c] in dict(excluded):
            continue
        if V < 3:
            unjudged[names[c]] = "a leave-one-out check needs at least 3 cameras"
        elif active.sum() < 3:
            unjudged[names[c]] = "only two cameras left to judge it against"
        elif not any(prep.frames[f][c] for f in keep):
            unjudged[names[c]] = "no detections in the checked frames"
        elif cnt[c] < options.camera_check_min_points:
            unjudged[names[c]] = (f"only {cnt[c]} keypoint detections matched people the other cameras "
                                  f"triangulate (< {options.camera_check_min_points})")
    return CameraCheck({n: float(m) for n, m in zip(names, med)}, {n: int(k) for n, k in zip(names, cnt)},
                       excluded, unjudged, {n: float(r) for n, r in zip(names, rot)},
                       {n: float(u) for n, u in zip(names, unm)})


def check_cameras(cameras: Union[Sequence[Camera], Mapping[str, Camera]], detections: DetectionSequence,
                  options: Optional[TriangulationOptions] = None) -> CameraCheck:
    """Check every camera of a sequence: per-camera leave-one-out median reprojection errors,
    rotations, and the cameras to exclude, with reasons."""
    opts = options or TriangulationOptions()
    prep = prepare(cameras, detections, opts.min_confidence)
    active = np.ones(len(prep.names), dtype=bool)
    body = body_conventions(prep)
    batch = build_batch(prep, associate_sequence(prep, opts, active))
    if opts.fix_body_sides:
        body_pass(batch, prep, opts, active, body)       # body flips are not calibration faults
    return check_cameras_prepared(prep, batch, opts, active, body)

"""Benchmark: robust triangulation of whole synthetic captures (totalcapture.triangulation).

    python bench/bench_triangulation.py [--repeats 5]

Scenes (a ring of cameras with distortion, random person-shaped keypoints, no model needed):
  pose2sim-like   100 frames x body25b (25)                        x 4 cameras, 1 person
  caliscope-like  267 frames x mediapipe33 + 2 x hand21 (75)        x 4 cameras, 1 person
  two-people      100 frames x body25b + 2 x hand21 + face70 (137)  x 6 cameras, 2 people
Detections get 2 px noise, 5% missing and 5% outliers (moved 50-300 px). Prints the median time
of `triangulate_sequence` (and with the camera check off), the mean 3D error and how many
outlier detections were used.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from totalcapture.synthetic.camera_rig import blob_person, camera_ring, detect
from totalcapture.triangulation import TriangulationOptions, triangulate_sequence


def scene(frames: int, conventions: list[str], n_cams: int, n_people: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    cams = camera_ring(n_cams, jitter=0.1, seed=seed)
    gt = {f: [blob_person(conventions, rng, centre=(0.9 * p, 0.6 * p, 1.0)) for p in range(n_people)]
          for f in range(frames)}
    det = detect(cams, gt, noise_px=2.0, seed=seed)
    outliers = {}
    for f, views in det.frames.items():
        for cam, people in views.items():
            for i, person in enumerate(people):
                for conv, a in person.keypoints.items():
                    gone = rng.random(len(a)) < 0.05
                    out = (rng.random(len(a)) < 0.05) & ~gone
                    d = rng.normal(size=(len(a), 2))
                    d *= rng.uniform(50, 300, size=(len(a), 1)) / np.linalg.norm(d, axis=1, keepdims=True)
                    a[out, :2] += d[out]
                    a[gone] = np.nan
                    outliers[(f, cam, i, conv)] = out
            if rng.random() < 0.5:
                people.reverse()          # no person order shared between views
    return cams, gt, det, outliers


def accuracy(result, gt):
    errs = []
    for f, people in gt.items():
        for truth in people:
            best = None
            for p in result.frames[f]:
                conv = next(iter(truth))
                e = np.nanmean(np.linalg.norm(p.keypoints[conv][:, :3] - truth[conv], axis=1))
                if best is None or e < best[0]:
                    best = (e, p)
            if best is None:
                continue
            for conv, X in truth.items():
                errs.append(np.linalg.norm(best[1].keypoints[conv][:, :3] - X, axis=1))
    e = np.concatenate(errs)
    return 1000 * float(np.nanmean(e)), 1000 * float(np.nanmedian(e)), float(np.isnan(e).mean())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    scenes = {
        "pose2sim-like (100 fr x 25 pts x 4 cams)": (100, ["body25b"], 4, 1),
        "caliscope-like (267 fr x 75 pts x 4 cams)": (267, ["mediapipe33", "hand21_left", "hand21_right"], 4, 1),
        "two-people (100 fr x 137 pts x 6 cams x 2)": (100, ["body25b", "hand21_left", "hand21_right", "face70"], 6, 2),
    }
    for name, spec in scenes.items():
        cams, gt, det, _ = scene(*spec)
        times, times_nocheck = [], []
        for _ in range(args.repeats):
            t = time.perf_counter()
            r = triangulate_sequence(cams, det)
            times.append(time.perf_counter() - t)
            t = time.perf_counter()
            triangulate_sequence(cams, det, TriangulationOptions(check_cameras=False))
            times_nocheck.append(time.perf_counter() - t)
        mean, med, missing = accuracy(r, gt)
        points = sum(p.keypoints[c].shape[0] for ps in r.frames.values() for p in ps for c in p.keypoints)
        print(f"{name}: {np.median(times):.3f} s ({np.median(times_nocheck):.3f} s without the camera "
              f"check), {points} points, error mean {mean:.1f} mm / median {med:.1f} mm, "
              f"{100 * missing:.1f}% missing, camera medians "
              f"{', '.join(f'{v:.1f}' for v in r.camera_median_px.values())} px, "
              f"excluded {r.excluded_cameras or 'none'}")


if __name__ == "__main__":
    main()

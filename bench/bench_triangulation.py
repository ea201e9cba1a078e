"""Benchmark: robust triangulation of whole synthetic captures (totalcapture.triangulation).

    python bench/bench_triangulation.py [--repeats 5]

Scenes (a ring of cameras with distortion, random person-shaped keypoints, no model needed):
  pose2sim-like   100 frames x body25b (25)                        x 4 cameras, 1 person
  caliscope-like  267 frames x mediapipe33 + 2 x hand21 (75)        x 4 cameras, 1 person
  two-people      100 frames x body25b + 2 x hand21 + face70 (137)  x 6 cameras, 2 people
Detections get 2 px noise, 5% missing and 5% outliers (moved 50-300 px). Prints the median time
of `triangulate_sequence` (and with the camera check off), the mean 3D error and how many
outlier detections were used.

    python bench/bench_triangulation.py --sweep [--real ../shared/data/real]

The camera-fault sweep on the two real captures: every camera rotated by 5 degrees about its x,
y and z axes (24 cases); prints whether it was excluded, the check's figures, and the subject's
distance to the reference (Pose2Sim: mean vs the TRC; caliscope: median vs its xyz) against the
same rig with that camera simply removed.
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


def sweep(real: str) -> None:
    import glob
    import os
    from totalcapture.cameras import DetectionSequence
    from totalcapture.io.calibration import read_calibration
    from totalcapture.synthetic.camera_rig import rotate_camera

    def load(name):
        if name == "pose2sim":
            from totalcapture.io.detections_openpose import read_openpose_sequence
            from totalcapture.io.trc_file import pose2sim_trc_keypoints, read_trc
            root = os.path.join(real, "pose2sim_balancing")
            cams = read_calibration(os.path.join(root, "Calib_qualisys.toml"))
            det = read_openpose_sequence(os.path.join(root, "pose"), layout="BODY_25B", cameras=[c.name for c in cams])
            trc = pose2sim_trc_keypoints(read_trc(glob.glob(os.path.join(root, "pose-3d", "*.trc"))[0]))
            return cams, det, {f: v[0]["body25b"][:, :3] for f, v in trc.items()}, "body25b", np.nanmean
        from totalcapture.io.detections_holistic_csv import read_holistic_xy_csv, read_holistic_xyz_csv
        root = os.path.join(real, "caliscope_4cam")
        hol = os.path.join(root, "recordings", "recording_1", "HOLISTIC")
        cams = read_calibration(os.path.join(root, "config.toml"))
        det = read_holistic_xy_csv(os.path.join(hol, "xy_HOLISTIC.csv"), cameras=[c.name for c in cams], face_mesh=False)
        xyz = read_holistic_xyz_csv(os.path.join(hol, "xyz_HOLISTIC.csv"), face_mesh=False)
        return (cams, det, {f: v["mediapipe33"][:, :3] for f, v in xyz.items() if "mediapipe33" in v},
                "mediapipe33", np.nanmedian)

    def subject(r, ref, conv):
        out = {}
        for f, ps in r.frames.items():
            cands = [(np.nanmedian(np.linalg.norm(p.keypoints[conv][:, :3] - ref[f], axis=1)), i)
                     for i, p in enumerate(ps) if f in ref and conv in p.keypoints
                     and np.isfinite(p.keypoints[conv][:, 0]).any()]
            if cands and min(cands)[0] < 0.3:
                out[f] = ps[min(cands)[1]].keypoints[conv][:, :3]
        return out

    for rig in ("pose2sim", "caliscope"):
        cams, det, ref, conv, stat = load(rig)
        base = triangulate_sequence(cams, det)
        sb = subject(base, ref, conv)
        d_base = 1000 * stat(np.concatenate([np.linalg.norm(sb[f] - ref[f], axis=1) for f in sb]))
        print(f"{rig}: unperturbed: excluded {base.excluded_cameras or 'none'}, {d_base:.1f} mm, {base.seconds:.2f} s, "
              f"leave-one-out rotations " + ", ".join(f"{k} {v:.1f}" for k, v in base.camera_check.rotation_deg.items()))
        for i, cam in enumerate(cams):
            names = [c for c in det.cameras if c != cam.name]
            det3 = DetectionSequence(names, {f: {c: v for c, v in vs.items() if c != cam.name}
                                             for f, vs in det.frames.items()})
            sw = subject(triangulate_sequence([c for c in cams if c.name != cam.name], det3), ref, conv)
            for ax, axis in (("x", (1, 0, 0)), ("y", (0, 1, 0)), ("z", (0, 0, 1))):
                bad = list(cams)
                bad[i] = rotate_camera(cam, 5.0, axis=axis)
                r = triangulate_sequence(bad, det)
                s = subject(r, ref, conv)
                both = sorted(set(s) & set(sw))
                d = 1000 * stat(np.concatenate([np.linalg.norm(s[f] - ref[f], axis=1) for f in both]))
                dw = 1000 * stat(np.concatenate([np.linalg.norm(sw[f] - ref[f], axis=1) for f in both]))
                diff = 1000 * np.nanmedian(np.concatenate([np.linalg.norm(s[f] - sw[f], axis=1) for f in both]))
                ok = r.excluded_cameras == [cam.name]
                why = r.camera_check.excluded[0][1].split(" (")[0] if r.camera_check.excluded else ""
                print(f"| {rig} | {cam.name} | {ax} | {'yes' if ok else 'NO'} | {', '.join(r.excluded_cameras) or '-'} "
                      f"| {why} | {d:.1f} | {dw:.1f} | {diff:.1f} | {r.seconds:.2f} |", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--sweep", action="store_true", help="the camera-fault sweep on the real captures")
    ap.add_argument("--real", default=None, help="folder of the real captures (default ../shared/data/real)")
    args = ap.parse_args()
    if args.sweep:
        import os
        sweep(args.real or os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "shared", "data", "real"))
        return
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

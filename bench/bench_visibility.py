"""Benchmark of the core's vertex visibility (cpp/render, `_core.visible_vertices`): time per view
and agreement with ray casting, on the real pose2sim capture's four 1088x1920 cameras.

    python bench/bench_visibility.py [--data ../shared/data/real] [--frames 0,50,99] [--repeats 30]
                                     [--downscales 1,2,4] [--png OUT.png] [--json OUT.json]

The Frank model is fitted to Pose2Sim's own triangulation (the TRC) of each frame; each camera's
visible vertices are computed at each downscale (median wall and CPU time of --repeats calls,
one thread, rasterisation, normals and all tests included) and compared with the Embree ray caster's truth
(evaluation/visibility_check.py): precision of the seen set (and counting vertices hidden by a
surface within 1 cm, in contact, as right), the occluded vertices it holds, recall outside a band
of rim_px + 1.25 downscale + 1 pixels around the depth image's edges, and the share of all truly
visible vertices kept.
With --png, a picture of one view: the z-buffer at each downscale and the vertices' verdicts.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np


def fitted_frames(data: Path, frames: list[int]):
    """(model, {frame: vertices}) fitted to the TRC of pose2sim_balancing."""
    from totalcapture import fit_frame
    from totalcapture.io.trc_file import pose2sim_trc_keypoints, read_trc
    from totalcapture.model.builder.build import build_models
    from totalcapture.model.frank_model import FrankModel
    model = FrankModel.load(build_models(progress=False)["frank"])
    trc = pose2sim_trc_keypoints(read_trc(next((data / "pose2sim_balancing" / "pose-3d").glob("*.trc"))))
    return model, {f: fit_frame(model, {"body25b": trc[f][0]["body25b"]}).vertices for f in frames}


def time_call(fn, repeats: int) -> tuple[float, float]:
    """Median wall and CPU milliseconds of a call (CPU time is what a loaded shared machine blurs least)."""
    fn()
    wall, cpu = [], []
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return float(np.median(wall)) * 1e3, float(np.median(cpu)) * 1e3


def picture(path: Path, vertices: np.ndarray, faces: np.ndarray, camera, downscales: list[int]) -> None:
    """The person's box of one view: the z-buffer at each downscale (near bright), then the vertices
    facing the camera on the full-resolution z-buffer: seen green, hidden red, on a rim yellow."""
    import cv2
    from totalcapture import _core
    from totalcapture.cameras.pinhole import pinhole_dict
    cam = pinhole_dict(camera)
    w, h = camera.size
    greys = []
    for s in downscales:
        z = _core.depth_buffer(vertices, faces, camera=cam, downscale=s)["depth"]
        z = cv2.resize(z, (w, h), interpolation=cv2.INTER_NEAREST)
        greys.append((s, z))
    hit = np.isfinite(greys[0][1])
    lo, hi = np.quantile(greys[0][1][hit], [0.01, 0.99])
    ys, xs = np.nonzero(hit)
    box = (max(ys.min() - 20, 0), min(ys.max() + 20, h), max(xs.min() - 20, 0), min(xs.max() + 20, w))

    def shade(z: np.ndarray) -> np.ndarray:
        g = np.where(np.isfinite(z), 70 + 170 * np.clip((hi - z) / max(hi - lo, 1e-9), 0, 1), 0).astype(np.uint8)
        return cv2.cvtColor(g, cv2.COLOR_GRAY2BGR)

    tiles = []
    for s, z in greys:
        tile = shade(z)[box[0]:box[1], box[2]:box[3]].copy()
        cv2.putText(tile, f"1/{s}", (8, 30), cv2.FONT_HERSHEY_SIMPLEX, 0.9, (255, 255, 255), 2)
        tiles.append(tile)
    out = _core.visible_vertices(vertices, faces, camera=cam, downscale=downscales[0])
    sight = np.asarray(out["sight"])
    names = list(_core.VERTEX_SIGHTS)
    canvas = shade(greys[0][1])
    x = vertices @ camera.R.T + camera.t
    uv = (x @ camera.K.T)[:, :2] / x[:, 2:3]
    for name, colour in (("hidden", (40, 40, 230)), ("rim", (0, 220, 255)), ("seen", (40, 200, 40))):
        for u, v in uv[sight == names.index(name)]:
            cv2.circle(canvas, (int(round(u)), int(round(v))), 1, colour, -1)
    canvas = canvas[box[0]:box[1], box[2]:box[3]].copy()
    cv2.putText(canvas, f"seen {int((sight == 0).sum())}", (8, 30), cv2.FONT_HERSHEY_SIMPLEX, 0.9, (255, 255, 255), 2)
    row = np.hstack(tiles + [canvas])
    cv2.imwrite(str(path), row)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=Path(__file__).resolve().parents[1].parent / "shared/data/real")
    ap.add_argument("--frames", default="0,50,99")
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("--downscales", default="1,2,4")
    ap.add_argument("--png", type=Path, help="write a picture of the first frame's first camera here")
    ap.add_argument("--json", type=Path, help="write the figures here")
    args = ap.parse_args()
    from totalcapture import _core
    from totalcapture.cameras.pinhole import pinhole_dict
    from totalcapture.evaluation.visibility_check import agreement, ray_cast_truth
    from totalcapture.io.calibration import read_calibration
    frames = [int(f) for f in args.frames.split(",")]
    downscales = [int(s) for s in args.downscales.split(",")]
    model, posed = fitted_frames(args.data, frames)
    faces = model.faces.astype(np.int32)
    cameras = read_calibration(args.data / "pose2sim_balancing" / "Calib_qualisys.toml")
    rim_px = 3.0
    rows = []
    for f, vertices in posed.items():
        for cam in cameras:
            truth = ray_cast_truth(vertices, faces, cam)
            for s in downscales:
                call = lambda: _core.visible_vertices(vertices, faces, camera=pinhole_dict(cam), downscale=s, rim_px=rim_px)
                ms, cpu_ms = time_call(call, args.repeats)
                a = agreement(call()["ids"], truth, band_px=rim_px + 1.25 * s + 1)
                rows.append({"frame": f, "camera": cam.name, "downscale": s, "ms": ms, "cpu_ms": cpu_ms, **a})
                print(f"frame {f:3d} {cam.name} 1/{s}: {ms:6.2f} ms ({cpu_ms:5.2f} CPU)  seen {a['seen']:5d} of {a['visible']:5d} visible  "
                      f"precision {a['precision']:.4f} / {a['precision_contact']:.4f} in contact (occluded "
                      f"{a['occluded_seen']})  recall {a['recall']:.4f} of {a['core']}", flush=True)
    print(f"\n{len(model.faces)} faces, {len(vertices)} vertices; {len(posed)} frames x {len(cameras)} views "
          f"(time: median; agreement: mean and least):")
    summary = {}
    for s in downscales:
        r = [x for x in rows if x["downscale"] == s]
        summary[s] = {"ms": float(np.median([x["ms"] for x in r])), "ms_max": max(x["ms"] for x in r),
                      "cpu_ms": float(np.median([x["cpu_ms"] for x in r])),
                      "occluded_seen": sum(x["occluded_seen"] for x in r)}
        for k in ("precision", "precision_contact", "recall", "kept"):
            summary[s][k] = float(np.mean([x[k] for x in r]))
            summary[s][k + "_min"] = min(x[k] for x in r)
        m = summary[s]
        print(f"  1/{s}: {m['ms']:.2f} ms per view (max {m['ms_max']:.2f}, CPU {m['cpu_ms']:.2f}); precision {m['precision']:.4f} "
              f"(min {m['precision_min']:.4f}), in contact {m['precision_contact']:.4f} (min "
              f"{m['precision_contact_min']:.4f}); recall {m['recall']:.4f} (min {m['recall_min']:.4f}); kept "
              f"{m['kept']:.3f} of the visible")
    if args.png:
        picture(args.png, posed[frames[0]], faces, cameras[0], downscales)
        print(f"wrote {args.png}")
    if args.json:
        args.json.write_text(json.dumps({"rows": rows, "summary": summary}, indent=1))


if __name__ == "__main__":
    main()

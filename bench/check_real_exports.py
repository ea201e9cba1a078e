"""Acceptance on real runs (issue 21): export GLB, BVH and NPZ, check them against Frank, write the
report and take screenshots of it in headless Chromium.

    python bench/check_real_exports.py RUN_DIR [RUN_DIR ...] [--docs docs/]

Per person: the GLB re-read with pygltflib and skinned with its own skin, weights and morph
targets against FrankModel.forward at 5 frames (the pose of the frame on the identity the GLB
bakes); the BVH read by bvhio against our joint positions at 5 frames; the NPZ re-posing the
fits exactly. With --docs, the viewer and the plots as JPEGs named after the run folder.
"""
from __future__ import annotations

import argparse
import io
import time
from pathlib import Path

import numpy as np


def check_run(run_dir: Path) -> dict:
    import bvhio
    from totalcapture.export import export_run, load_motion
    from totalcapture.export.axes import points_y_up
    from totalcapture.export.bvh import held_rows
    from totalcapture.export.glb_skinning import GlbFile
    from totalcapture.export.motion import identity_deviation_m, read_motion
    from totalcapture.export.run_reader import load_run_model, open_run
    from totalcapture.export.skeleton import build_skeleton, posed_world
    run = open_run(run_dir)
    model = load_run_model(run)
    out = {}
    for fmt in ("glb", "bvh", "npz"):
        t = time.perf_counter()
        export_run(run_dir, fmt)
        out[f"{fmt}_s"] = time.perf_counter() - t
    for person in run.people:
        motion = read_motion(run, model, person)
        keyed = np.flatnonzero(motion.fitted)
        baked = motion.baked(model)
        picks = keyed[np.linspace(0, len(keyed) - 1, 5).round().astype(int)]
        glb = GlbFile.read(run.path / "export" / f"p{person}.glb")
        key_of = {int(r): k for k, r in enumerate(keyed)}
        glb_err = max(float(np.linalg.norm(glb.skinned_vertices(key_of[int(r)]) - points_y_up(model.forward(baked[r])),
                                           axis=1).max()) for r in picks)
        skin = glb.gltf.asset.extras["totalcapture"]["skinning"]
        sk = build_skeleton(model, motion.identity_params)
        root = bvhio.readAsHierarchy(str(run.path / "export" / f"p{person}.bvh"))
        joints = {j.Name: j for j, _, _ in root.layout()}
        held = held_rows(motion.fitted)
        bvh_err = 0.0
        for r in picks:
            root.loadPose(int(r))
            ours = points_y_up(posed_world(model, sk, baked[held[r]])[:, :3, 3])
            theirs = np.array([joints[n].PositionWorld for n in sk.names])
            bvh_err = max(bvh_err, float(np.linalg.norm(theirs - ours, axis=1).max()))
        npz = load_motion(run.path / "export" / f"p{person}.npz")
        exact = all(np.array_equal(npz.mesh(model, int(motion.frames[r])), model.forward(motion.params[r])) for r in picks)
        dev = identity_deviation_m(model, motion)
        out[f"p{person}"] = {"frames": int(len(keyed)), "glb_max_mm": glb_err * 1e3, "bvh_max_mm": bvh_err * 1e3,
                             "npz_exact": exact, "skin_4_influences_max_mm": skin["skin_max_mm"],
                             "skin_over_1mm_vertices": skin["skin_over_1mm_vertices"],
                             "corrective_targets": skin["corrective_targets"],
                             "corrected_max_mm": skin["corrected_max_mm"], "worst_joint_sets": skin["worst_joint_sets"][:3],
                             "frames_with_another_identity": int(np.sum(dev > 0)),
                             "identity_shift_max_mm": float(np.nanmax(dev) * 1e3)}
    return out


def screenshots(report: Path, docs: Path, name: str) -> None:
    import shutil
    from PIL import Image
    from playwright.sync_api import sync_playwright
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=shutil.which("chromium"),
                                    args=["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"])
        page = browser.new_page(viewport={"width": 1200, "height": 900})
        errors = []
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.goto(report.resolve().as_uri())
        page.wait_for_function("document.body.dataset.viewerReady === '1'", timeout=180_000)
        slider = page.locator("#tc-slider")
        slider.fill(str(int(int(slider.get_attribute("max")) * 0.6)))
        shots = {"viewer": page.locator(".viewer").screenshot(),
                 "plots": page.locator("section:nth-of-type(4)").screenshot()}
        browser.close()
    for kind, png in shots.items():
        image = Image.open(io.BytesIO(png)).convert("RGB")
        image.thumbnail((1000, 1000))
        image.save(docs / f"report_{name}_{kind}.jpg", quality=80)
    print(f"  screenshots: {', '.join(str(docs / f'report_{name}_{k}.jpg') for k in shots)}; console errors: {errors}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--docs", type=Path)
    args = ap.parse_args()
    from totalcapture.report import write_report
    for run in args.runs:
        print(f"{run}:")
        for k, v in check_run(run).items():
            print(f"  {k}: {v if not isinstance(v, float) else round(v, 2)}")
        t = time.perf_counter()
        report = write_report(run)
        print(f"  report {report} in {time.perf_counter() - t:.1f} s, {report.stat().st_size / 1e6:.1f} MB")
        if args.docs:
            screenshots(report, args.docs, run.name)


if __name__ == "__main__":
    main()

"""The demo (README command 1): build the part models, pose them, write meshes and pictures.

Each demo person is one sampled MakeHuman phenotype, projected into the identity space of every
part; the face and hands ride on the body's head and wrist joints (seam stitching comes with the
Frank model).
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Optional

import numpy as np

from . import demo_poses as dp
from .model.part_attachment import attach_to_joint
from .model.part_model import PartModel
from .render.mesh_render import MeshItem, render_meshes

SKIN = (0.86, 0.70, 0.60)
PART_COLOURS = {"body": SKIN, "face": (0.90, 0.72, 0.62), "left_hand": (0.88, 0.70, 0.58),
                "right_hand": (0.88, 0.70, 0.58)}


def pose_person(models: dict[str, PartModel], identities: dict[str, np.ndarray], body_pose: str,
                hand_shape: str, expression: str, translation=(0.0, 0.0, 0.0)) -> dict[str, tuple]:
    """Posed (vertices, faces) of each part; body triangles under the parts are dropped."""
    body = models["body"]
    bpose = dp.body_pose(body.joint_names, body_pose, body.rest_shape(identities["body"])[1], body.parents)
    t = np.asarray(translation, dtype=np.float64)
    frames = body.joint_transforms(bpose, identities["body"], t)
    out = {}
    covered = np.zeros(body.num_vertices, dtype=bool)
    for name, attach in (("face", "head"), ("left_hand", "hand_l"), ("right_hand", "hand_r")):
        part = models[name]
        if name == "face":
            # The face's root is the neck: ride on the body's neck, turn its head with the body's.
            local = np.zeros((part.num_joints, 3))
            local[part.joint_names.index("head")] = bpose[body.joint_names.index("head")]
            frame = frames[body.joint_names.index("neck_01")]
            expr = dp.expression(part.expression_names, expression)
        else:
            local = dp.hand_pose(part.joint_names, hand_shape, "l" if name == "left_hand" else "r")
            frame = frames[body.joint_names.index(attach)]
            expr = None
        pose, trans = attach_to_joint(part, frame, identities[name], local)
        out[name] = (part.forward(pose, identities[name], expr, trans), part.faces)
        cov = part.extra_arrays["body_vertex_ids"]
        inner = np.ones(len(cov), dtype=bool)
        inner[part.extra_arrays["seam_vertex_ids"]] = False   # keep body triangles at the seam
        covered[cov[(cov >= 0) & inner]] = True
    v = body.forward(bpose, identities["body"], None, t)
    keep = ~covered[body.faces].all(axis=1)
    out["body"] = (v, body.faces[keep])
    return {k: out[k] for k in ("body", "face", "left_hand", "right_hand")}


def _write_meshes(parts: dict[str, tuple], stem: Path) -> list[Path]:
    import trimesh
    scene = trimesh.Scene()
    for name, (v, f) in parts.items():
        mesh = trimesh.Trimesh(v, f, process=False)
        mesh.visual.face_colors = np.append(np.array(PART_COLOURS[name]) * 255, 255).astype(np.uint8)
        scene.add_geometry(mesh, node_name=name, geom_name=name)
    merged = trimesh.util.concatenate([trimesh.Trimesh(v, f, process=False) for v, f in parts.values()])
    paths = [stem.with_suffix(".obj"), stem.with_suffix(".ply"), stem.with_suffix(".glb")]
    for path, obj in zip(paths, (merged, merged, scene)):
        tmp = path.with_name(path.stem + ".tmp" + path.suffix)
        obj.export(tmp)
        tmp.replace(path)
    return paths


def fit_synthetic_frames(frank_path, ctx_assets, out_dir: Path, say, seeds=(0, 1)) -> dict[str, list[str]]:
    """Fit the stitched model to synthetic frames (all keypoints, noise, 10% missing) and
    draw each fit beside its ground truth."""
    from .assets.source import open_assets
    from .fitting import fit_frame
    from .io.frame_file import fit_result_dict, write_fit_result, write_frame
    from .io.mesh_file import write_mesh
    from .model.builder.asset_context import AssetContext
    from .model.frank_model import FrankModel
    from .synthetic.frames import make_frame
    conv = ["body25", "hand21_left", "hand21_right", "face70"]
    model = FrankModel.load(frank_path)
    out: dict[str, list[str]] = {"fits": [], "fit_pictures": []}
    with open_assets(ctx_assets) as src:
        ctx = AssetContext(src)
        frames = [make_frame(model, s, conv, missing=0.1, ctx=ctx) for s in seeds]
    items = []
    for k, (seed, f) in enumerate(zip(seeds, frames)):
        stem = out_dir / f"fit_frame{seed}"
        write_frame(stem.with_suffix(".frame.json"), f.keypoints, frame=seed, source="synthetic")
        r = fit_frame(model, {c: f.keypoints[c] for c in conv})
        write_fit_result(stem.with_suffix(".fit.json"), fit_result_dict(r, model, str(frank_path), frame=str(seed)))
        write_mesh(stem.with_suffix(".obj"), r.vertices, model.faces)
        err = np.mean(np.concatenate([np.linalg.norm(r.keypoints[c] - f.clean[c], axis=1) for c in conv]))
        vert = np.linalg.norm(r.vertices - f.vertices, axis=1).mean()
        say(f"fit of synthetic frame {seed}: keypoint error {err * 1e3:.1f} mm, vertex error {vert * 1e3:.1f} mm, "
            f"{r.seconds * 1e3:.0f} ms")
        out["fits"] += [str(stem.with_suffix(".fit.json")), str(stem.with_suffix(".obj"))]
        # Ground truth (grey) and fit (skin), side by side, facing the camera.
        shift = np.array([2.0 * k, 0.0, 0.0]) - f.vertices.mean(0)
        gt_pts = np.concatenate([f.keypoints[c][:, :3] for c in conv])
        gt_pts = gt_pts[np.isfinite(gt_pts).all(axis=1)]
        items.append(MeshItem(f.vertices + shift, model.faces, (0.62, 0.64, 0.68)))
        items.append(MeshItem(r.vertices + shift + [0.8, 0, 0], model.faces, SKIN, points=gt_pts + shift + [0.8, 0, 0]))
    pic = out_dir / "fits.png"
    heading = [np.degrees(f.params[model.block("body_pose")][2]) for f in frames]
    render_meshes(items, pic, views=((heading[0], 5),), size_px=700,
                  title="synthetic frames: ground truth (grey) and fit (skin) with the noisy keypoints (red)")
    out["fit_pictures"].append(str(pic))
    return out


def studio_silhouettes(frank_path, out_dir: Path, say) -> dict[str, list[str]]:
    """A small synthetic studio capture (depth sensors, clothes, clutter) fitted body-only, with
    keypoints and with keypoints + ICP: the silhouette table and overlap picture (the paper's
    comparison; bench/bench_silhouettes.py runs the full 50 frames)."""
    from .evaluation.studio_comparison import BenchConfig, markdown_table, run_bench, write_outputs
    from .model.frank_model import FrankModel
    cfg = BenchConfig(frames=2, n_colour=8, colour_scale=0.15, n_depth=6, depth_scale=0.5, picture_cameras=4)
    say("studio: 2 frames, 8 colour cameras, 6 depth sensors; fitting body-only, Frank, Frank + ICP")
    report = run_bench(cfg, model=FrankModel.load(frank_path), log=lambda m: say("  " + m))
    write_outputs(report, out_dir, "totalcapture demo (studio part: 2 frames; the 50-frame table is in "
                                   "docs/silhouettes.md)")
    say("studio silhouette accuracy:\n" + markdown_table(report))
    return {"pictures": [str(out_dir / "overlap.png")], "tables": [str(out_dir / "silhouettes.md")]}


def run_demo(out_dir: Path = Path("demo_output"), assets: Optional[str] = None,
             progress: bool = True) -> dict[str, list[str]]:
    from .assets.source import open_assets
    from .model.builder.asset_context import AssetContext
    from .model.builder.build import build_models
    from .model.builder.person_identity import person_identities

    t0 = time.perf_counter()
    say = (lambda m: print(f"[{time.perf_counter() - t0:6.1f}s] {m}", file=sys.stderr, flush=True)) \
        if progress else (lambda m: None)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = build_models(assets=assets, progress=progress)
    models = {name: PartModel.load(p) for name, p in paths.items() if name != "frank"}
    say("models loaded: " + ", ".join(f"{n} {m.num_vertices} vertices" for n, m in models.items()))
    with open_assets(assets) as src:
        ctx = AssetContext(src)
        people = [person_identities(ctx, models, seed) for seed in (11, 22, 33, 44)]
    scenes = [("rest", "open", "neutral"), ("wave", "relaxed", "smile"),
              ("step", "fist", "surprise"), ("reach", "point", "wink")]
    written: dict[str, list[str]] = {"meshes": [], "pictures": []}
    items = []
    for i, ((bp, hs, ex), ident) in enumerate(zip(scenes, people)):
        parts = pose_person(models, ident, bp, hs, ex, translation=(1.0 * i, 0.0, 0.0))
        written["meshes"] += [str(p) for p in _write_meshes(parts, out_dir / f"person{i}_{bp}")]
        items += [MeshItem(v, f, PART_COLOURS[n]) for n, (v, f) in parts.items()]
        say(f"person {i}: pose {bp}, hands {hs}, expression {ex}")
    for view, label in (((0, 5), "front"), ((35, 12), "three_quarter")):
        pic = out_dir / f"people_{label}.png"
        render_meshes(items, pic, views=(view,), size_px=700,
                      title=f"totalcapture demo: four MakeHuman people, body + face + hands ({label})")
        written["pictures"].append(str(pic))
    # Close-ups: expressions on the face, hand shapes on the left hand.
    face = models["face"]
    fitems = []
    for k, ex in enumerate(dp.EXPRESSIONS):
        root = face.rest_shape(people[k % 4]["face"])[1][0]   # line the heads up by the neck
        v = face.forward(None, people[k % 4]["face"], dp.expression(face.expression_names, ex),
                         np.array([0.25 * k, 0.0, 0.0]) - root)
        fitems.append(MeshItem(v, face.faces, PART_COLOURS["face"]))
    pic = out_dir / "faces.png"
    render_meshes(fitems, pic, views=((0, 0), (70, 0)), size_px=420,
                  title="face expressions: " + ", ".join(dp.EXPRESSIONS))
    written["pictures"].append(str(pic))
    hand = models["left_hand"]
    hitems = []
    for k, hs in enumerate(dp.HAND_SHAPES):
        v = hand.forward(dp.hand_pose(hand.joint_names, hs, "l"), people[0]["left_hand"], None,
                         np.array([0.0, 0.0, -0.25 * k]))
        hitems.append(MeshItem(v, hand.faces, PART_COLOURS["left_hand"]))
    pic = out_dir / "hands.png"
    render_meshes(hitems, pic, views=((0, 0), (90, 0)), size_px=800,
                  title="left hand: " + ", ".join(dp.HAND_SHAPES))
    written["pictures"].append(str(pic))
    for part in (fit_synthetic_frames(paths["frank"], ctx_assets=assets, out_dir=out_dir, say=say),
                 studio_silhouettes(paths["frank"], out_dir=out_dir / "studio", say=say)):
        for key, files in part.items():
            written.setdefault(key, []).extend(files)
    (out_dir / "demo_summary.json").write_text(json.dumps(written, indent=1))
    say(f"wrote {len(written['meshes'])} meshes and {len(written['pictures'])} pictures to {out_dir}")
    return written

"""The paper's silhouette comparison on the synthetic studio: body-only vs Frank vs Frank + ICP vs
Adam + ICP (used by bench/bench_silhouettes.py, the demo and the tests).

Every frame is a studio capture of a ground-truth person (studio.ground_truth.make_person, seed =
config.seed + frame): a skin outside the model's basis, clothes and hair. The fits get that
person's keypoints with Gaussian noise (10 / 5 / 2 mm for body / hands / face); all rows of a
frame see the same noisy keypoints. Rows: (i) body only: BODY_25, hands and face at rest (the
SMPL-like baseline); (ii) Frank: BODY_25 + both hands + face 70; (iii) Frank + ICP: the same and
the merged depth cloud. Per row: silhouette IoU against the captured silhouettes, recall,
precision, the distance from the ground-truth surface (skin and clothed) to the fit, fit time.
(iv) Adam, keypoints and (v) Adam + ICP fit the learned model (adam.tcm) to the same inputs; the
studio people here (seeds from config.seed) are never among Adam's training people (seeds 100000..).
"""
from __future__ import annotations

import inspect
import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable, Optional

import numpy as np

ALL_CONVENTIONS = ("body25", "hand21_left", "hand21_right", "face70")
ROWS = {"body_only": ("(i) body only (BODY_25; hands, face at rest)", ("body25",)),
        "frank": ("(ii) Frank, keypoints", ALL_CONVENTIONS),
        "frank_icp": ("(iii) Frank, keypoints + ICP", ALL_CONVENTIONS),
        "adam": ("(iv) Adam, keypoints", ALL_CONVENTIONS),
        "adam_icp": ("(v) Adam, keypoints + ICP", ALL_CONVENTIONS)}
FRANK_ROWS = ("body_only", "frank", "frank_icp")
ADAM_ROWS = ("adam", "adam_icp")
ICP_ROWS = ("frank_icp", "adam_icp")
PAPER_IOU = {"body_only": (84.79, 4.55), "frank": (85.91, 4.57), "frank_icp": (87.68, 4.53), "adam_icp": (87.74, 4.18)}


@dataclass
class BenchConfig:
    frames: int = 50
    seed: int = 0
    colour_scale: float = 0.25        # of the rig's 1920x1080 colour images
    n_colour: int = 30
    n_depth: int = 10
    depth_scale: float = 1.0
    missing: float = 0.0              # fraction of keypoints dropped
    icp_cloud: str = "merged"         # merged: the whole cloud; person: only person-labelled points
    rows: tuple[str, ...] = FRANK_ROWS     # + ADAM_ROWS with an Adam model
    picture_frame: int = 0
    picture_cameras: int = 4
    sigma_m: dict[str, float] = field(default_factory=lambda: {"body": 0.01, "hands": 0.005, "face": 0.002})
    icp_changes: dict = field(default_factory=dict)   # IcpOptions fields changed for row (iii), e.g. {"searches": 2}


def quick_config(frames: int = 2, seed: int = 0) -> BenchConfig:
    """Small images, few cameras: a test-sized run of the whole pipeline."""
    return BenchConfig(frames=frames, seed=seed, colour_scale=0.08, n_colour=6, n_depth=3, depth_scale=0.25,
                       picture_cameras=2)


def icp_available() -> bool:
    """Does fit_frame take a point cloud yet (the lead is adding `cloud=`)?"""
    from ..fitting import fit_frame
    return "cloud" in inspect.signature(fit_frame).parameters


def noisy_keypoints(person, conventions, rng: np.random.Generator, sigma_m: dict[str, float],
                    missing: float) -> dict[str, np.ndarray]:
    """(K, 4) x, y, z, confidence per convention: the person's true keypoints plus Gaussian noise
    by group, as synthetic.frames.make_frame draws them; `missing` of them NaN."""
    from ..keypoints.groups import group_of
    out = {}
    for name in conventions:
        clean = person.keypoints[name]
        k = clean + rng.normal(scale=sigma_m.get(group_of(name), 0.0), size=clean.shape)
        kp = np.concatenate([k, rng.uniform(0.6, 1.0, size=(len(k), 1))], axis=1)
        kp[rng.random(len(k)) < missing] = np.nan
        out[name] = kp
    return out


def _cloud_for_icp(capture, which: str):
    if which == "merged":
        return capture.merged
    if which == "person":       # an oracle segmentation: what ICP gets if the floor and boxes were removed
        from ..studio import is_person
        return capture.merged.subset(is_person(capture.merged.labels))
    raise ValueError(f"icp_cloud: expected merged or person, got {which!r}")


def run_bench(config: BenchConfig, model=None, ctx=None,
              log: Callable[[str], None] = lambda s: print(s, flush=True), adam=None) -> dict:
    """Every frame, every row: fit, render, compare. Returns the report (also per frame and camera).
    `adam` (an AdamModel learned from `model`) fits the Adam rows."""
    from ..evaluation.silhouettes import OverlapStats, SilhouetteRenderer, overlaps
    from ..evaluation.surface_distance import MeshDistance, surface_distance
    from ..fitting import FitError, fit_frame
    from ..studio import CaptureOptions, Studio
    from ..studio.ground_truth import make_person
    if model is None or ctx is None:
        from ..assets.source import open_assets
        from ..model.builder.asset_context import AssetContext
        from ..model.builder.build import build_models
        from ..model.frank_model import FrankModel
        model = model or FrankModel.load(build_models(progress=False)["frank"])
        ctx = ctx or AssetContext(open_assets())
    unknown = [r for r in config.rows if r not in ROWS]
    if unknown:
        raise ValueError(f"rows: unknown {unknown}; known: {', '.join(ROWS)}")
    if adam is None and any(r in ADAM_ROWS for r in config.rows):
        raise ValueError(f"rows: {', '.join(r for r in config.rows if r in ADAM_ROWS)} need `adam`, the learned model")
    if adam is not None:
        from ..model.adam_model import check_adam_source
        check_adam_source(adam.metadata["path"], model.metadata["path"])
    has_icp = icp_available()
    rows = [r for r in config.rows if r not in ICP_ROWS or has_icp]
    studio = Studio.default(n_colour=config.n_colour, n_depth=config.n_depth, depth_scale=config.depth_scale)
    per_row = {r: {"overlaps": [], "skin_mm": [], "clothed_mm": [], "fit_s": [], "failed": [], "warnings": {}}
               for r in rows}
    picture: dict = {}
    t_start = time.perf_counter()
    for i in range(config.frames):
        seed = config.seed + i
        t0 = time.perf_counter()
        person = make_person(model, ctx, seed)
        want_picture = i == config.picture_frame
        capture = studio.capture(person, seed, CaptureOptions(colour_scale=config.colour_scale,
                                                              colour_images=want_picture, depth_colour=False))
        renderer = SilhouetteRenderer.for_capture(studio, capture)
        kp_all = noisy_keypoints(person, ALL_CONVENTIONS, np.random.default_rng([seed, 5]), config.sigma_m,
                                 config.missing)
        visible = person.scene_mesh()
        t_gt = time.perf_counter() - t0
        if want_picture:
            picture = {"frame": i, "seed": seed, "gt": capture.silhouettes, "colour": capture.colour,
                       "cameras": [c.name for c in capture.colour_cameras], "fits": {}}
        line = [f"frame {i + 1}/{config.frames} (seed {seed}, {', '.join(person.garments)}): studio {t_gt:.1f} s"]
        for r in rows:
            kp = {c: kp_all[c] for c in ROWS[r][1]}
            extra = {"cloud": _cloud_for_icp(capture, config.icp_cloud)} if r in ICP_ROWS else {}
            fitted_model = adam if r in ADAM_ROWS else model
            t0 = time.perf_counter()
            try:
                opts = None
                if r == "frank_icp" and config.icp_changes:
                    from ..fitting import FitOptions, IcpOptions
                    opts = FitOptions(icp=IcpOptions(**config.icp_changes))
                fit = fit_frame(fitted_model, kp, opts, **extra)
            except FitError as e:
                per_row[r]["failed"].append({"frame": i, "error": str(e)})
                line.append(f"{r}: FAILED ({e})")
                continue
            per_row[r]["fit_s"].append(time.perf_counter() - t0)
            for w in getattr(fit, "warnings", None) or []:    # e.g. ICP's cloud subsampled
                per_row[r]["warnings"][w] = per_row[r]["warnings"].get(w, 0) + 1
            masks = renderer.render(fit.vertices, fitted_model.faces)
            ov = overlaps(capture.silhouettes, masks)
            target = MeshDistance(fit.vertices, fitted_model.faces)
            skin = surface_distance(person.skin, model.faces, None, None, dst=target)
            clothed = surface_distance(visible.vertices, visible.faces, None, None, dst=target)
            per_row[r]["overlaps"].append(ov)
            per_row[r]["skin_mm"].append(skin.mean * 1e3)
            per_row[r]["clothed_mm"].append(clothed.mean * 1e3)
            if want_picture:
                picture["fits"][r] = masks
            iou = np.nanmean([o.iou for o in ov]) * 100
            line.append(f"{r}: IoU {iou:.1f}% skin {skin.mean * 1e3:.1f} mm fit {per_row[r]['fit_s'][-1]:.2f} s")
        log("; ".join(line))
    report = {"config": asdict(config), "icp_available": has_icp, "seconds": time.perf_counter() - t_start,
              "cameras": [c.name for c in studio.colour_cameras(config.colour_scale)],
              "camera_rings": [int(c.meta.get("ring", -1)) for c in studio.colour_cameras(config.colour_scale)],
              "image_size": list(studio.colour_cameras(config.colour_scale)[0].size), "rows": {}}
    for r in ROWS:
        if r not in config.rows:
            continue
        if r not in per_row:
            report["rows"][r] = {"title": ROWS[r][0], "available": False}
            continue
        d = per_row[r]
        stats = OverlapStats.of(d["overlaps"]) if d["overlaps"] else None
        entry = {"title": ROWS[r][0], "available": True, "frames": len(d["overlaps"]), "failed": d["failed"],
                 "warnings": d["warnings"]}
        if stats is not None:
            entry.update(stats.summary())
            entry.update(skin_mm_mean=float(np.mean(d["skin_mm"])), skin_mm_std=float(np.std(d["skin_mm"])),
                         clothed_mm_mean=float(np.mean(d["clothed_mm"])), clothed_mm_std=float(np.std(d["clothed_mm"])),
                         fit_s_mean=float(np.mean(d["fit_s"])), fit_s_median=float(np.median(d["fit_s"])),
                         per_camera_iou=[_pct(x) for x in stats.per_camera()],
                         per_frame={"iou": [[_pct(x) for x in row] for row in stats.iou],
                                    "recall": [[_pct(x) for x in row] for row in stats.recall],
                                    "precision": [[_pct(x) for x in row] for row in stats.precision],
                                    "skin_mm": d["skin_mm"], "clothed_mm": d["clothed_mm"], "fit_s": d["fit_s"]})
        report["rows"][r] = entry
    report["picture"] = picture
    return report


def _pct(fraction: float) -> Optional[float]:
    """Percent for JSON (NaN, an unscored image, becomes null)."""
    return float(100.0 * fraction) if np.isfinite(fraction) else None


def markdown_table(report: dict) -> str:
    """The comparison table (the paper's numbers alongside, for the same rows)."""
    head = ("| row | frames | IoU % mean / std (images) | IoU % mean / std (frames) | recall % | precision % "
            "| GT skin → fit mm | GT clothed → fit mm | fit s (median) | paper % |")
    lines = [head, "|" + " --- |" * (head.count("|") - 1)]
    for r, e in report["rows"].items():
        paper = "%.2f / %.2f" % PAPER_IOU[r] if r in PAPER_IOU else ""
        if not e["available"]:
            lines.append(f"| {e['title']} | not available yet: fit_frame takes no `cloud` | | | | | | | | {paper} |")
            continue
        if not e["frames"]:
            lines.append(f"| {e['title']} | 0 ({len(e['failed'])} failed) | | | | | | | | {paper} |")
            continue
        failed = f" ({len(e['failed'])} failed)" if e["failed"] else ""
        lines.append(f"| {e['title']} | {e['frames']}{failed} | {e['iou_mean']:.2f} / {e['iou_std']:.2f} "
                     f"| {e['iou_frame_mean']:.2f} / {e['iou_frame_std']:.2f} | {e['recall_mean']:.1f} "
                     f"| {e['precision_mean']:.1f} | {e['skin_mm_mean']:.1f} ± {e['skin_mm_std']:.1f} "
                     f"| {e['clothed_mm_mean']:.1f} ± {e['clothed_mm_std']:.1f} | {e['fit_s_median']:.2f} | {paper} |")
    return "\n".join(lines)


def ring_table(report: dict) -> str:
    """Mean IoU per ring of cameras (0 = lowest): low cameras see legs and skirts, high ones
    shoulders and hair."""
    rings = np.array(report["camera_rings"])
    names = sorted(set(rings.tolist()))
    lines = ["| row | " + " | ".join(f"ring {k} IoU %" for k in names) + " |", "|" + " --- |" * (len(names) + 1)]
    for e in report["rows"].values():
        if e.get("per_camera_iou"):
            cams = np.array([np.nan if x is None else x for x in e["per_camera_iou"]])
            lines.append(f"| {e['title']} | " + " | ".join(f"{np.nanmean(cams[rings == k]):.1f}" for k in names) + " |")
    return "\n".join(lines)


def picture_of(report: dict, n_cameras: int) -> Optional[np.ndarray]:
    """Rows: the colour image, then each fitted row's overlap (red GT only, green fit only,
    yellow both) in `n_cameras` cameras spread over the rig, cropped to the person."""
    from ..evaluation.overlap_picture import crop_box, overlap_picture, overlap_sheet
    from ..evaluation.silhouettes import SilhouetteOverlap
    pic = report.get("picture") or {}
    if not pic.get("fits"):
        return None
    gt, colour, names = pic["gt"], pic["colour"], pic["cameras"]
    cams = np.unique(np.linspace(0, len(gt) - 1, n_cameras).round().astype(int))
    crops = {c: crop_box([gt[c]] + [m[c] for m in pic["fits"].values()], margin=8) for c in cams}
    tiles, captions, titles = [], [], []
    if colour and colour[0] is not None:
        tiles.append([colour[c][crops[c]] for c in cams])
        captions.append([names[c] for c in cams])
        titles.append("input")
    for r, masks in pic["fits"].items():
        tiles.append([overlap_picture(gt[c], masks[c], colour[c] if colour[c] is not None else None)[crops[c]]
                      for c in cams])
        captions.append([f"IoU {100 * SilhouetteOverlap.of(gt[c], masks[c]).iou:.1f}%" for c in cams])
        titles.append(ROWS[r][0].split(" ", 1)[0] + " " + r)
    return overlap_sheet(tiles, captions, titles, scale=2.0 if gt[0].shape[0] < 400 else 1.0)


def write_outputs(report: dict, out: Path, command: str) -> None:
    from ..evaluation.overlap_picture import write_png
    out.mkdir(parents=True, exist_ok=True)
    cfg = report["config"]
    pic = picture_of(report, cfg["picture_cameras"])
    if pic is not None:
        write_png(out / "overlap.png", pic)
    w, h = report["image_size"]
    md = [
        "# Silhouette accuracy on the synthetic studio",
        "",
        f"Command: `{command}`",
        "",
        f"{cfg['frames']} frames (ground-truth people of seeds {cfg['seed']}..{cfg['seed'] + cfg['frames'] - 1}), "
        f"{len(report['cameras'])} colour cameras at {w}x{h}, keypoint noise body / hands / face "
        f"{cfg['sigma_m']['body'] * 1e3:g} / {cfg['sigma_m']['hands'] * 1e3:g} / {cfg['sigma_m']['face'] * 1e3:g} mm, "
        f"{cfg['missing'] * 100:g}% missing; ICP cloud: {cfg['icp_cloud']}. Run time {report['seconds']:.0f} s.",
        "",
        markdown_table(report),
        "",
        "IoU = |G ∩ F| / |G ∪ F| per camera image, G the captured silhouette (person visible), F the fitted mesh "
        "ray-cast with the same renderer and the same occluders (floor, boxes); 'images' = mean / std over every "
        "(frame, camera), 'frames' = over the frames' camera means. Recall |G ∩ F| / |G|, precision |G ∩ F| / |F|. "
        "Distances: area-weighted mean of the exact point-to-triangle distance from the ground-truth surface to the "
        "fitted mesh, ± std over frames; 'skin' is the true body surface under the clothes, 'clothed' the surface the "
        "cameras see (garments, hair, bare skin). The paper's column is CMU Panoptic data (SMPL for row (i)): "
        "different people, clothes and cameras, so compare the gaps between rows, not the values.",
        "",
        ring_table(report),
        "",
        "overlap.png: red = ground truth only, green = fitted only, yellow = both.",
    ]
    for e in report["rows"].values():
        if e.get("warnings"):
            n = sum(e["warnings"].values())
            md += ["", f"{e['title']}: {n} fit warnings, e.g. `{next(iter(e['warnings']))}`"]
    (out / "silhouettes.md").write_text("\n".join(md) + "\n")
    slim = {k: v for k, v in report.items() if k != "picture"}
    (out / "silhouettes.json").write_text(json.dumps(slim, indent=1) + "\n")

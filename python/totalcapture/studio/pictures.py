"""Pictures of one studio frame, to check by eye: depth maps, colour images with the silhouette
outline and projected ground-truth vertices, the labelled merged point cloud, the rig from above.

    python -m totalcapture.studio.pictures OUT_DIR [--seed N] [--assets PATH]
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Optional

import cv2
import numpy as np

from .capture import StudioCapture
from .scene import Label

LABEL_RGB = {Label.SKIN: (230, 170, 140), Label.CLOTHES: (40, 90, 220), Label.HAIR: (120, 60, 20),
             Label.FLOOR: (150, 150, 150), Label.CLUTTER: (230, 140, 30), Label.FLYING: (255, 0, 255),
             Label.WALL: (200, 195, 180)}


def _write(path: Path, image_rgb: np.ndarray) -> None:
    tmp = str(path) + ".tmp.png"
    img = image_rgb[..., ::-1] if image_rgb.ndim == 3 else image_rgb
    if not cv2.imwrite(tmp, img):
        raise OSError(f"{path}: cannot write the image")
    os.replace(tmp, path)


def depth_picture(depth: np.ndarray, near: float = 1.0, far: float = 4.5) -> np.ndarray:
    """Turbo colour map, near = red, far = blue, holes black."""
    t = np.clip((far - depth) / (far - near), 0, 1)
    rgb = cv2.applyColorMap((t * 255).astype(np.uint8), cv2.COLORMAP_TURBO)[..., ::-1].copy()
    rgb[depth <= 0] = 0
    return rgb


def colour_with_checks(cap: StudioCapture, i: int) -> np.ndarray:
    """Colour image with the silhouette's outline (green) and the projected vertices of the
    ground-truth mesh (red dots, every 7th): dots off the person mean a projection mismatch."""
    img = cap.colour[i].copy()
    sil = cap.silhouettes[i].astype(np.uint8)
    contours, _ = cv2.findContours(sil, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    cv2.drawContours(img, contours, -1, (0, 255, 0), 1)
    if cap.person is not None:
        uv = cap.colour_cameras[i].project(cap.person.vertices[::7])
        h, w = sil.shape
        for u, v in uv[np.isfinite(uv).all(axis=1)]:
            if 0 <= u < w and 0 <= v < h:
                img[int(round(v)), int(round(u))] = (255, 0, 0)
    return img


def cloud_views(cap: StudioCapture, path: Path, max_points: int = 120_000) -> None:
    """The merged cloud from above and from the side, one colour per label, sensor centres as
    black triangles."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from ..render.mesh_render import save_figure
    m = cap.merged
    rng = np.random.default_rng(0)
    pick = rng.choice(len(m), size=min(max_points, len(m)), replace=False)
    pts, lab = m.points[pick], m.labels[pick]
    fig, axes = plt.subplots(1, 3, figsize=(18, 6.5), dpi=100)
    views = (("top (x, y)", 0, 1), ("side (x, z)", 0, 2), ("side (y, z)", 1, 2))
    for ax, (title, a, b) in zip(axes, views):
        order = np.argsort(pts[:, 3 - a - b]) if title.startswith("side") else np.argsort(pts[:, 2])
        cols = np.array([LABEL_RGB.get(int(k), (0, 0, 0)) for k in lab[order]]) / 255.0
        ax.scatter(pts[order, a], pts[order, b], s=0.3, c=cols, linewidths=0)
        sc = m.sensor_centre
        ax.scatter(sc[:, a], sc[:, b], marker="^", c="k", s=30)
        ax.set_title(title)
        ax.set_aspect("equal")
    handles = [plt.Line2D([], [], marker="o", ls="", color=np.array(c) / 255, label=Label(k).name.lower())
               for k, c in LABEL_RGB.items()]
    axes[0].legend(handles=handles, loc="upper right", fontsize=8)
    save_figure(fig, path, title=f"merged cloud: {len(m)} points from {len(cap.depth_cameras)} depth sensors")


def rig_view(cap: StudioCapture, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from ..render.mesh_render import save_figure
    fig = plt.figure(figsize=(8, 8), dpi=100)
    ax = fig.add_subplot(projection="3d")
    for cams, colour, name in ((cap.colour_cameras, "tab:blue", "colour"), (cap.depth_cameras, "tab:red", "depth")):
        c = np.array([k.centre for k in cams])
        axis = np.array([k.R[2] for k in cams]) * 0.4
        ax.scatter(c[:, 0], c[:, 1], c[:, 2], c=colour, label=name)
        ax.quiver(c[:, 0], c[:, 1], c[:, 2], axis[:, 0], axis[:, 1], axis[:, 2], color=colour)
    if cap.person is not None:
        v = cap.person.vertices[::20]
        ax.scatter(v[:, 0], v[:, 1], v[:, 2], s=1, c="k")
    ax.set_box_aspect((1, 1, 0.6))
    ax.legend()
    save_figure(fig, path, title="rig: camera centres and optical axes")


def write_pictures(cap: StudioCapture, out: Path, depth_ids=(0, 5), colour_ids=(0, 7, 14, 21, 28)) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for i in depth_ids:
        if i < len(cap.depth):
            p = out / f"depth_{cap.depth_cameras[i].name}.png"
            _write(p, np.hstack([depth_picture(cap.depth_clean[i]), depth_picture(cap.depth[i])]))
            written.append(p)
            p = out / f"depth_colour_{cap.depth_cameras[i].name}.png"
            labels = cap.depth_labels[i]
            lab_rgb = np.zeros(labels.shape + (3,), np.uint8)
            for k, c in LABEL_RGB.items():
                lab_rgb[labels == k] = c
            _write(p, lab_rgb)
            written.append(p)
    ids = [i for i in colour_ids if i < len(cap.colour) and cap.colour[i] is not None]
    if ids:
        p = out / "colour_checks.png"
        _write(p, np.vstack([np.hstack([colour_with_checks(cap, i) for i in ids[k:k + 3]]
                                       + [np.zeros_like(cap.colour[ids[0]])] * (3 - len(ids[k:k + 3])))
                             for k in range(0, len(ids), 3)]))
        written.append(p)
        p = out / "silhouettes.png"
        _write(p, np.hstack([cap.silhouettes[i].astype(np.uint8) * 255 for i in ids]))
        written.append(p)
    p = out / "cloud_labels.png"
    cloud_views(cap, p)
    written.append(p)
    p = out / "rig.png"
    rig_view(cap, p)
    written.append(p)
    if cap.person is not None:
        from ..render.mesh_render import MeshItem, render_meshes
        mesh = cap.person.scene_mesh()
        items = [MeshItem(mesh.vertices, mesh.faces[(mesh.colours == c).all(axis=1)], color=tuple(c / 255.0))
                 for c in np.unique(mesh.colours, axis=0)]
        p = out / "person.png"
        render_meshes(items, p, views=((0, 5), (90, 5), (180, 5), (270, 5)),
                      title=f"ground truth: {', '.join(cap.person.garments)}")
        written.append(p)
    return written


def _sequence_image(truth, camera: str, index: int) -> np.ndarray:
    """BGR frame `index` of a camera of a rendered sequence, from its video or its kept images."""
    if truth.manifest["files"]["videos"]:
        path = truth.path("videos") / f"{camera}.mp4"
        cap = cv2.VideoCapture(str(path))
        cap.set(cv2.CAP_PROP_POS_FRAMES, index)
        ok, bgr = cap.read()
        cap.release()
        if not ok:
            raise ValueError(f"{path}: no frame {index}")
        return bgr
    return cv2.imread(str(truth.path("images") / camera / f"{int(truth.frames[index]):06d}.png"))


def _draw_detections(bgr: np.ndarray, people, body_only: bool) -> None:
    for p in people:
        for conv, a in p.keypoints.items():
            if body_only and not conv.startswith("body"):
                continue
            for u, v, _ in a[np.isfinite(a[:, 0])]:
                cv2.circle(bgr, (int(round(u)), int(round(v))), 3 if conv.startswith("body") else 1, (40, 230, 40), -1,
                           cv2.LINE_AA)


def sequence_sheet(folder: str | Path, path: str | Path, frames: int = 4, cameras: int = 4, width: int = 320,
                   keypoints: Optional[str] = "all", crop: bool = False) -> Path:
    """A contact sheet of a rendered sequence: `frames` evenly spaced frames (rows) x the first
    `cameras` cameras (columns), each `width` pixels wide, with the detections as green dots
    (`keypoints` "all", "body" or None). `crop`: each camera's column cut to the box around the
    person's true keypoints over the frames shown. Read from the videos (or the kept images)."""
    from ..io.calibration import read_calibration
    from ..io.detections_openpose import openpose_file_path, read_openpose_json
    from ..io.sequence_file import read_sequence
    truth = read_sequence(folder)
    n = len(truth.frames)
    picks = sorted({int(round(v)) for v in np.linspace(0, n - 1, min(frames, n))})
    cams = read_calibration(truth.path("calibration"))[:cameras]
    layout = truth.manifest["detections"]["layout"]
    columns = []
    for cam in cams:
        box = (0, 0, cam.size[0], cam.size[1])
        if crop:
            uv = np.concatenate([cam.project(k[picks].reshape(-1, 3)) for k in truth.keypoints.values()])
            uv = uv[np.isfinite(uv).all(axis=1)]
            pad = 0.12 * (uv[:, 1].max() - uv[:, 1].min())
            box = (max(0, int(uv[:, 0].min() - pad)), max(0, int(uv[:, 1].min() - pad)),
                   min(cam.size[0], int(uv[:, 0].max() + pad)), min(cam.size[1], int(uv[:, 1].max() + pad)))
        tiles = []
        for i in picks:
            bgr = _sequence_image(truth, cam.name, i)
            if keypoints:
                people = read_openpose_json(openpose_file_path(truth.path("detections"), cam.name, int(truth.frames[i])),
                                            layout)
                _draw_detections(bgr, people, keypoints == "body")
            bgr = bgr[box[1]:box[3], box[0]:box[2]]
            tile = cv2.resize(bgr, (width, int(round(bgr.shape[0] * width / bgr.shape[1]))), interpolation=cv2.INTER_AREA)
            cv2.putText(tile, f"{cam.name} frame {int(truth.frames[i])}", (5, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                        (255, 255, 255), 1, cv2.LINE_AA)
            tiles.append(tile)
        columns.append(tiles)
    height = max(t.shape[0] for col in columns for t in col)
    rows = [np.concatenate([cv2.copyMakeBorder(col[r], 0, height - col[r].shape[0], 0, 0, cv2.BORDER_CONSTANT)
                            for col in columns], axis=1) for r in range(len(picks))]
    path = Path(path)
    _write(path, np.concatenate(rows, axis=0)[..., ::-1])
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m totalcapture.studio.pictures", description=__doc__.split("\n")[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--seed", type=int, default=4)
    ap.add_argument("--assets", default=None, help="MakeHuman assets (wheel or folder); default as for model build")
    a = ap.parse_args(argv)
    from ..assets.source import open_assets
    from ..model.builder.asset_context import AssetContext
    from ..model.builder.build import build_models
    from ..model.frank_model import FrankModel
    from .capture import Studio
    from .ground_truth import make_person
    from .scene import SceneOptions
    paths = build_models(assets=a.assets, progress=False)
    model = FrankModel.load(paths["frank"])
    ctx = AssetContext(open_assets(a.assets))
    t0 = time.perf_counter()
    person = make_person(model, ctx, a.seed)
    t_person = time.perf_counter() - t0
    studio = Studio.default(SceneOptions(seed=a.seed))
    studio.capture(person, seed=a.seed)              # warm: rays of every camera
    t0 = time.perf_counter()
    cap = studio.capture(person, seed=a.seed)
    t_frame = time.perf_counter() - t0
    for p in write_pictures(cap, a.out):
        print(p)
    print(f"person {t_person:.2f} s, frame {t_frame:.2f} s", {k: round(v, 2) for k, v in cap.timings.items()},
          f"merged cloud {len(cap.merged)} points", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

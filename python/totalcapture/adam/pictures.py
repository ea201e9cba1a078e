"""Pictures of Adam to check by eye (docs/adam.md): the mean shape, the first identity components
at ±2σ, and registered training people next to the clouds they were registered to.

    python -m totalcapture.adam.pictures OUT_DIR [--adam PATH]
"""
from __future__ import annotations

import argparse
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from ..model.adam_model import AdamModel
from ..render.mesh_render import MeshItem, _view_matrix, render_meshes, save_figure

SKIN = (0.80, 0.68, 0.58)
REGISTERED = (0.60, 0.75, 0.85)


def mean_and_components(adam: AdamModel, path: Path, components: int = 4) -> None:
    """The mean, then each of the first components at -2σ and +2σ (coefficients are standard
    normal), side by side: a row from the front and a row from the side."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.image as mpimg
    import matplotlib.pyplot as plt
    import tempfile
    shapes = [np.zeros(adam.num_identity)]
    for k in range(min(components, adam.num_identity)):
        for sign in (-2, 2):
            c = np.zeros(adam.num_identity)
            c[k] = sign
            shapes.append(c)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for view, spacing in (((0, 5), 0.9), ((90, 5), 0.55)):
            axis = np.array([spacing, 0.0, 0.0]) if view[0] == 0 else np.array([0.0, spacing, 0.0])   # left to right
            items = [MeshItem(adam.rest_shape(c)[0] + axis * i, adam.faces, color=SKIN if i == 0 else REGISTERED)
                     for i, c in enumerate(shapes)]
            png = Path(tmp) / f"{view[0]}.png"
            render_meshes(items, png, views=(view,), size_px=430)
            rows.append(mpimg.imread(png))
    width = max(r.shape[1] for r in rows)
    fig, axes = plt.subplots(len(rows), 1, figsize=(width / 100, sum(r.shape[0] for r in rows) / 100 + 0.5))
    for ax, img in zip(axes, rows):
        ax.imshow(img)
        ax.axis("off")
    labels = ["mean"] + [f"{k + 1}: {s:+d}σ" for k in range(min(components, adam.num_identity)) for s in (-2, 2)]
    save_figure(fig, path, "Adam's identity space, front and side: " + " | ".join(labels))


def _draw_mesh(ax, vertices: np.ndarray, faces: np.ndarray, rot: np.ndarray, color) -> None:
    from matplotlib.collections import PolyCollection
    light = np.array([-0.35, 0.45, 0.82])
    light /= np.linalg.norm(light)
    tri = (vertices @ rot.T)[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True) + 1e-12
    front = n[:, 2] > 0
    shade = 0.18 + 0.82 * np.clip(n[front] @ light, 0, 1) ** 0.8
    order = np.argsort(tri[front][:, :, 2].mean(axis=1))
    ax.add_collection(PolyCollection(tri[front][order][:, :, :2], facecolors=np.clip(shade[order, None] * np.asarray(color), 0, 1),
                                     edgecolors="none", antialiased=False))


def registered_people(people: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray, str]], faces: np.ndarray,
                      path: Path, azimuth: float = 30.0) -> None:
    """One column per person: the person's cloud (coloured by depth), Frank's fit, and the
    registered (displaced) mesh over the cloud. `people`: (cloud points, Frank's mesh,
    registered mesh, caption)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rot = _view_matrix(azimuth, 5)
    fig, axes = plt.subplots(3, len(people), figsize=(2.6 * len(people), 9.0), squeeze=False)
    for col, (cloud, frank_mesh, registered, caption) in enumerate(people):
        c = cloud @ rot.T
        lo, hi = c[:, :2].min(0) - 0.05, c[:, :2].max(0) + 0.05
        axes[0, col].scatter(c[:, 0], c[:, 1], s=0.05, c=c[:, 2], cmap="viridis")
        axes[0, col].set_title(caption, fontsize=8)
        _draw_mesh(axes[1, col], frank_mesh, faces, rot, SKIN)
        axes[2, col].scatter(c[:, 0], c[:, 1], s=0.05, c="k", alpha=0.35)
        _draw_mesh(axes[2, col], registered, faces, rot, REGISTERED)
        for row in range(3):
            ax = axes[row, col]
            ax.set_xlim(lo[0], hi[0])
            ax.set_ylim(lo[1], hi[1])
            ax.set_aspect("equal")
            ax.axis("off")
    for row, label in enumerate(("the depth cloud (person points)", "Frank: keypoints + ICP", "registered, over the cloud")):
        axes[row, 0].text(-0.05, 0.5, label, transform=axes[row, 0].transAxes, rotation=90, va="center", ha="right",
                          fontsize=8)
    save_figure(fig, path, "Adam's training people: cloud, Frank's fit, the normal displacement onto the cloud")


def registered_examples(adam_path: Path, seeds: Sequence[int], frame: int = 0):
    """(cloud, Frank's mesh, registered mesh, caption) of training people, from the work folder
    (the registered mesh) and the training studio (the cloud, captured again: the seeds fix it)."""
    from ..assets.source import open_assets
    from ..model.builder.asset_context import AssetContext
    from ..model.frank_model import FrankModel
    from ..studio import is_person
    from .options import AdamOptions
    from .person import RegisteredPerson
    from .training_set import TrainingStudio
    from ..model.adam_model import check_adam_source
    from ..model.builder.build import build_models
    adam = AdamModel.load(adam_path)
    frank_path = build_models(progress=False)["frank"]
    check_adam_source(adam_path, frank_path)
    frank = FrankModel.load(frank_path)
    options = AdamOptions.from_dict(adam.metadata["adam"]["options"])
    studio = TrainingStudio(frank, AssetContext(open_assets()), options)
    out = []
    for seed in seeds:
        reg = RegisteredPerson.load(adam_path.parent / "work" / f"person_{seed}.npz")
        person = studio.person(seed)
        frame_data = studio.frame(person, seed, frame)
        cloud = frame_data.cloud.points[is_person(frame_data.cloud.labels)]
        out.append((cloud, frank.forward(reg.frank_params[frame]), reg.posed[frame],
                    f"person {seed}: {', '.join(reg.garments)}"))
    return frank.faces, out


def main(argv: Optional[list[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out", type=Path)
    ap.add_argument("--adam", type=Path, help="adam.tcm (default: the one `totalcapture model build` makes)")
    ap.add_argument("--people", type=int, nargs="*", help="training seeds to show (default: the first 4)")
    args = ap.parse_args(argv)
    path = args.adam
    if path is None:
        from ..model.builder.build import build_models
        from .build import build_adam
        from .real_captures import default_real_data
        path = build_adam(build_models(progress=False)["frank"], real_data=default_real_data())
    adam = AdamModel.load(path)
    args.out.mkdir(parents=True, exist_ok=True)
    mean_and_components(adam, args.out / "adam_components.png")
    seeds = args.people or adam.metadata["adam"]["training_people"][:4]
    faces, people = registered_examples(Path(path), seeds)
    registered_people(people, faces, args.out / "adam_registered.png")
    print(args.out / "adam_components.png", args.out / "adam_registered.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

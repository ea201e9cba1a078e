"""Render docs/keypoints_face.png, docs/keypoints_hand.png and docs/keypoints_body.png.

    PYTHONPATH=python python -m totalcapture.keypoints.pictures [--out docs]
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from .regressors import apply_regressor, build_keypoint_regressor
from .render import render_keypoints


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs")
    a = ap.parse_args(argv)
    from ..assets.source import open_assets
    from ..model.builder.asset_context import AssetContext
    ctx = AssetContext(open_assets())
    mesh = ctx.mesh
    V = mesh.vertices
    seg = ctx.segmentation
    out = Path(a.out)
    tris, _ = mesh.triangles(mesh.faces_of_groups(["body", "helper-l-eye", "helper-r-eye"]))

    def subset(ids):
        m = np.zeros(len(V), dtype=bool)
        m[ids] = True
        return tris[m[tris].all(axis=1)]

    # Face: head skin in front of the ears plus the eyeballs.
    head = np.concatenate([seg.closed_vertices("head", "eye_cavity.L", "eye_cavity.R",
                                               "mouth_cavity"),
                           mesh.group_vertices["helper-l-eye"], mesh.group_vertices["helper-r-eye"]])
    ft = subset(head)
    ft = ft[V[ft][:, :, 1].mean(axis=1) < -0.03]
    kp = apply_regressor(build_keypoint_regressor("face70"), V)
    render_keypoints(V, ft, kp, [str(i) for i in range(len(kp))], out / "keypoints_face.png",
                     views=((0, 0), (35, 0)), height_px=1000,
                     title="face70 (iBUG-68 + pupils 68 right, 69 left) on the base mesh; "
                           "hollow = hidden in this view")

    # Left hand, palm side and back.
    hand = seg.closed_vertices("hand.L")
    kp = apply_regressor(build_keypoint_regressor("hand21_left"), V)
    render_keypoints(V, subset(hand), kp, [str(i) for i in range(len(kp))],
                     out / "keypoints_hand.png", views=((150, -60), (-30, 60)), height_px=800,
                     title="hand21_left: 0 wrist, 1-4 thumb, 5-8 index, 9-12 middle, 13-16 ring, "
                           "17-20 pinky (base -> tip); joints drawn inside the hand are hollow",
                     occlusion_tol=0.02)

    # Body with BODY_25, front and side.
    body = np.arange(13380)
    kp = apply_regressor(build_keypoint_regressor("body25"), V)
    render_keypoints(V, subset(np.concatenate([body, mesh.group_vertices["helper-l-eye"],
                                               mesh.group_vertices["helper-r-eye"]])),
                     kp, [str(i) for i in range(len(kp))], out / "keypoints_body.png",
                     views=((0, 0), (90, 0)), height_px=1100, font_size=8,
                     title="body25 (OpenPose BODY_25); joints are inside the body (hollow)",
                     occlusion_tol=0.2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

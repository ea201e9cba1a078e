"""Regenerate the keypoint tables in data_schema/conventions/ from the assets.

    PYTHONPATH=python python -m totalcapture.keypoints.generate            # surface tables
    PYTHONPATH=python python -m totalcapture.keypoints.generate --fit      # + joint regressors
    PYTHONPATH=python python -m totalcapture.keypoints.generate --check    # compare, write nothing

The convention tables depend only on the base mesh (surface points, fast); the joint regressors
(``joint_regressors.json``) are fitted on 300 sampled people and posed samples of the built
part models (about 15 s) and only rewritten with ``--fit``.
"""
from __future__ import annotations

import argparse
import json
import sys

from .layouts import LAYOUTS, RIG, TORSO
from .surface_points import all_points


def _key(kind: str, arg) -> tuple:
    return (kind, tuple(arg) if isinstance(arg, (list, tuple)) else arg)


def _flip(name: str) -> str:
    return name[:-2] + {"_l": "_r", "_r": "_l"}[name[-2:]] if name[-2:] in ("_l", "_r") else name


def _side(kind: str, arg) -> str:
    if kind == "mean":
        return "middle"
    return {"_l": "left", "_r": "right"}.get(arg[-2:], "middle")


def convention_table(name: str, points: dict) -> dict:
    layout = LAYOUTS[name]
    index_of = {_key(k, a): i for i, (_, (k, a)) in enumerate(layout.keypoints)}
    torso = {_key(k, a) for k, a in TORSO} if layout.group == "body" else set()
    kps = []
    for i, (kname, (kind, arg)) in enumerate(layout.keypoints):
        if kind == "joint":
            d = {"joint": arg, "rig": RIG}
        elif kind == "mean":
            d = {"mean_of_joints": list(arg), "rig": RIG}
        else:
            d = dict(points[arg].to_json())
            d["landmark"] = arg
        entry = {"index": i, "name": kname, "side": _side(kind, arg), "definition": d}
        if _key(kind, arg) in torso:
            entry["torso"] = True
        if kind != "mean":
            j = index_of.get(_key(kind, _flip(arg)))
            if j is not None and j != i:
                entry["mirror"] = j
        kps.append(entry)
    return {
        "kind": "keypoint_convention", "name": name, "group": layout.group, "num_keypoints": len(kps),
        "units": "metres", "reference": layout.reference,
        "vertex_ids": "hm08 base mesh (19158 vertices): skin < 13380 is also the stitched mesh's "
                      "vertex id; 14598..14741 are eyeball helper vertices (mapped by the "
                      "stitched model)",
        "generator": "python -m totalcapture.keypoints.generate (docs/keypoints.md)",
        "keypoints": kps,
    }


def dumps(obj) -> str:
    return json.dumps(obj, indent=1, sort_keys=False) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fit", action="store_true", help="refit joint_regressors.json too")
    ap.add_argument("--check", action="store_true", help="only compare with the committed files")
    ap.add_argument("--assets", default=None)
    a = ap.parse_args(argv)
    from ..assets.source import open_assets
    from ..model.builder.asset_context import AssetContext
    from .regressors import conventions_dir
    ctx = AssetContext(open_assets(a.assets) if a.assets else open_assets())
    points = all_points(ctx)
    files = {f"{n}.json": dumps(convention_table(n, points)) for n in LAYOUTS}
    if a.fit:
        from ..model.builder.build import build_models
        from ..model.part_model import PartModel
        from .joint_fit import N_POSED, POSE_SIGMA, fit_joint_regressors
        paths = build_models(progress=False)
        models = {k: PartModel.load(paths[k]) for k in ("body", "left_hand")}
        jr = fit_joint_regressors(ctx, models=models)
        jr = {"kind": "joint_regressors", "rig": RIG, "units": "metres",
              "fit": {"train_people": 300, "heldout_people": 50, "posed_samples": N_POSED,
                      "pose_sigma_rad": POSE_SIGMA,
                      "method": "NNLS with sum-to-one row on a 12-sector ring support, rest "
                                "people + posed part-model samples; right = mirror of left "
                                "(totalcapture.keypoints.joint_fit)"}, **jr}
        files["joint_regressors.json"] = dumps(jr)
    d = conventions_dir()
    d.mkdir(exist_ok=True)
    bad = []
    for fname, text in files.items():
        path = d / fname
        if a.check:
            if not path.exists() or path.read_text(encoding="utf-8") != text:
                bad.append(fname)
        else:
            path.write_text(text, encoding="utf-8")
    if bad:
        print("differ from the generator: " + ", ".join(bad), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())

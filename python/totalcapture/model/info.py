"""Human-readable summary of a model file (`totalcapture model info`)."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .part_model import PartModel


def describe_stitched(path: str | os.PathLike) -> str:
    from .frank_model import FrankModel
    f = FrankModel.load(path)
    lines = [f"{path}", f"  name frank (stitched), {Path(path).stat().st_size / 1e6:.1f} MB",
             f"  unified vertices {f.num_vertices}, triangles {len(f.faces)}, parameters {f.num_params}",
             "  blocks: " + ", ".join(f"{b['name']} {b['size']}" for b in f.blocks),
             "  parts: " + ", ".join(f"{n} {p.num_vertices} vertices / {p.num_joints} joints"
                                     for n, p in f.parts.items()),
             "  attachments: " + ", ".join(f"{n} on {j}" for n, j in f.attach_joint.items()),
             "  keypoints: " + ", ".join(f"{c} {len(r[0]) - 1}" for c, r in f.keypoint_regressors.items()),
             f"  source: {f.metadata['source']['assets']}, licence {f.metadata['source']['licence']}"]
    return "\n".join(lines)


def describe_learned(path: str | os.PathLike) -> str:
    from .adam_model import AdamModel
    a = AdamModel.load(path)
    meta, info = a.metadata, a.metadata.get("adam", {})
    ident = meta.get("identity", {})
    ev = np.asarray(ident.get("explained_variance", []))
    held = info.get("heldout_mean_vertex_error_m", {})
    regs = info.get("regressors", {})
    lines = [f"{path}", f"  name adam (learned), {Path(path).stat().st_size / 1e6:.1f} MB",
             f"  vertices {a.num_vertices} ({a.skin_vertices} skin), triangles {len(a.faces)}, joints {a.lbs.num_joints}, "
             f"identity {a.num_identity}, expressions {a.lbs.num_expressions}, parameters {a.num_params}",
             "  blocks: " + ", ".join(f"{b['name']} {b['size']}" for b in a.blocks),
             f"  skinning: {len(a.lbs.skin_weights)} weights, {np.diff(a.lbs.skin_indptr).max()} influences at most",
             f"  identity PCA: {ident.get('training_samples')} registered people, variance kept {ev.sum():.4f}"
             + (f"; held-out error at K={list(held)[-1]}: {list(held.values())[-1] * 1e3:.1f} mm" if held else ""),
             "  keypoints: " + ", ".join(f"{c} {len(r[0]) - 1}" + (f" ({regs[c]})" if c in regs else "")
                                         for c, r in a.keypoint_regressors.items()),
             f"  learned from Frank {str(info.get('frank_sha256', '?'))[:12]}, real captures "
             f"{str(info.get('real_data_sha256', 'none'))[:12]}",
             f"  source: {meta['source']['assets']}, licence {meta['source']['licence']}"]
    return "\n".join(lines)


def describe_model_file(path: str | os.PathLike) -> str:
    from ..io.model_file import read_model_file
    kind = read_model_file(path)[0].get("kind")
    if kind == "stitched":
        return describe_stitched(path)
    if kind == "learned":
        return describe_learned(path)
    m = PartModel.load(path)
    meta = m.metadata
    size = Path(path).stat().st_size
    infl = np.diff(m.skin_indptr)
    lo, hi = m.vertices.min(0), m.vertices.max(0)
    lines = [
        f"{path}",
        f"  name {m.name} ({meta.get('kind', 'part')}), format {'.'.join(map(str, meta['format_version']))}, "
        f"{size / 1e6:.1f} MB",
        f"  vertices {m.num_vertices}, triangles {len(m.faces)}, joints {m.num_joints}, "
        f"identity {m.num_identity}, expressions {m.num_expressions}, parameters {m.num_params}",
        f"  skinning: {len(m.skin_weights)} weights, {infl.max()} influences at most",
        f"  extent (m): x {lo[0]:.3f}..{hi[0]:.3f}, y {lo[1]:.3f}..{hi[1]:.3f}, z {lo[2]:.3f}..{hi[2]:.3f}",
        f"  units {meta['units']}, axes up {meta['axes']['up']}, forward {meta['axes']['forward']}, "
        f"left {meta['axes']['left']}",
        "  joints: " + ", ".join(f"{n}<{m.joint_names[p] if p >= 0 else '-'}" for n, p in zip(m.joint_names, m.parents)),
    ]
    if m.expression_names:
        lines.append(f"  expressions: {', '.join(m.expression_names)}")
    ident = meta.get("identity", {})
    if ident.get("explained_variance"):
        ev = np.asarray(ident["explained_variance"])
        lines.append(f"  identity PCA: {ident.get('training_samples')} samples, variance kept {ev.sum():.4f}")
    if m.extra_arrays:
        lines.append("  extra arrays: " + ", ".join(f"{k} {list(v.shape)}" for k, v in m.extra_arrays.items()))
    src = meta["source"]
    lines.append(f"  source: {src['assets']} (sha256 {src.get('sha256', '?')[:12]}), licence {src['licence']}")
    lines.append(f"  generator: {meta['generator']}")
    return "\n".join(lines)

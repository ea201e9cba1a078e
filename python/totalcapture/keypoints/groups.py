"""What a keypoint convention's table says beyond its points: its group and torso points.

    group_of("hand21_left")          # 'hands' (body, hands or face: the table's `group`)
    torso_indices("body25")          # [1, 2, 5, 8, 9, 12]: the keypoints flagged `torso`
    group_extent_m("body")           # (0.25, 3.0): plausible spread, from conventions/groups.json

The fitter weighs, starts and checks each group its own way; the stitched model stores these
facts per convention (model/builder/frank_builder.py), so fitting reads them from the model.
"""
from __future__ import annotations

from functools import lru_cache

from .regressors import load_convention, load_keypoint_groups


@lru_cache(maxsize=None)
def group_of(convention: str) -> str:
    """body, hands or face (the table's `group`); an unknown convention raises ValueError."""
    return load_convention(convention)["group"]


@lru_cache(maxsize=None)
def _torso(convention: str) -> tuple[int, ...]:
    return tuple(k["index"] for k in load_convention(convention)["keypoints"] if k.get("torso"))


def torso_indices(convention: str) -> list[int]:
    """Indices of the keypoints flagged `torso` (only body conventions have them)."""
    return list(_torso(convention))


def group_extent_m(group: str) -> tuple[float, float]:
    """(low, high) plausible spread in metres of one person's keypoints of the group."""
    groups = load_keypoint_groups()
    if group not in groups:
        raise ValueError(f"group: expected one of {', '.join(groups)}, got {group!r}")
    lo, hi = groups[group]["extent_m"]
    return float(lo), float(hi)

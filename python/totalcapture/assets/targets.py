"""MakeHuman morph targets (``*.target`` / ``*.target.gz``) and the local-modifier catalogue.

A target is a sparse list of lines ``vertex dx dy dz`` (0-based ids, MakeHuman decimetres,
Y up). We return the ids and the offsets converted to metres/Z-up with the same linear map as the
vertices, with no offset since a target is a displacement. ``mpfb2/targets/target.json`` groups
the local (non-macro) targets into modifiers: a slider whose negative side loads one target and
positive side another (e.g. ``nose-width-decr|incr``), optionally per body side (l-/r-).
"""
from __future__ import annotations

import gzip
from dataclasses import dataclass
from typing import Optional

import numpy as np

from .base_mesh import N_VERTICES
from .coords import mh_to_world
from .source import AssetError, AssetSource

TARGETS_DIR = "mpfb2/targets"
TARGET_JSON = f"{TARGETS_DIR}/target.json"

#: target.json groups that make up the face (head shape, features and the neck, which the
#: face part model needs to blend into the body). Measured: 139 declared pairs.
FACE_GROUPS = ("cheek", "chin", "ears", "eyebrows", "eyes", "forehead", "head", "mouth", "neck",
               "nose")
#: target.json groups of the hands (11 modifiers: 5 sided + 1 unsided).
HAND_GROUPS = ("hands",)


@dataclass
class Target:
    """Sparse displacement: ``delta[ids] = deltas`` (metres, Z up), zero elsewhere."""

    ids: np.ndarray     #: (n,) i4 vertex ids, unique
    deltas: np.ndarray  #: (n,3) f8

    def dense(self, n_vertices: int = N_VERTICES) -> np.ndarray:
        """(V,3) dense displacement."""
        out = np.zeros((n_vertices, 3))
        out[self.ids] = self.deltas
        return out

    @property
    def n_moved(self) -> int:
        """Vertices with a non-zero offset (files sometimes list zero rows)."""
        return int(np.count_nonzero(np.any(self.deltas != 0.0, axis=1)))


def parse_target(data: bytes, convert: bool = True, name: str = "target",
                 n_vertices: Optional[int] = None) -> Target:
    """Parse target bytes (gzip detected by magic number); '#' lines are comments.

    Repeated vertex ids are summed so the result can be applied with plain fancy indexing.
    """
    if data[:2] == b"\x1f\x8b":
        try:
            data = gzip.decompress(data)
        except (OSError, EOFError) as exc:
            raise AssetError(f"{name}: corrupt gzip ({exc})") from exc
    text = data.decode("ascii", errors="strict")
    if "#" in text:
        text = "\n".join(ln for ln in text.splitlines() if not ln.lstrip().startswith("#"))
    tokens = text.split()
    if len(tokens) % 4:
        raise AssetError(f"{name}: expected 'vertex dx dy dz' lines, got {len(tokens)} numbers")
    if not tokens:
        return Target(np.zeros(0, np.int32), np.zeros((0, 3)))
    try:
        arr = np.asarray(tokens, dtype=np.float64).reshape(-1, 4)
    except ValueError as exc:
        raise AssetError(f"{name}: non-numeric entry ({exc})") from exc
    ids = arr[:, 0].astype(np.int64)
    if np.any(arr[:, 0] != ids) or ids.min() < 0 or (n_vertices and ids.max() >= n_vertices):
        raise AssetError(f"{name}: vertex ids must be integers in [0, {n_vertices})")
    d = mh_to_world(arr[:, 1:]) if convert else arr[:, 1:].copy()
    if len(np.unique(ids)) != len(ids):
        uniq, inv = np.unique(ids, return_inverse=True)
        acc = np.zeros((len(uniq), 3))
        np.add.at(acc, inv, d)
        ids, d = uniq, acc
    return Target(ids.astype(np.int32), d)


def read_target(source: AssetSource, rel: str, convert: bool = True) -> Target:
    """Read one target file from the assets (path relative to anny/data)."""
    return parse_target(source.read_bytes(rel), convert=convert, name=rel,
                        n_vertices=N_VERTICES)


def list_targets(source: AssetSource, prefix: str = TARGETS_DIR) -> list:
    """Relative paths of all ``.target``/``.target.gz`` files under ``prefix``."""
    return [p for p in source.list(prefix) if p.endswith(".target.gz") or p.endswith(".target")]


@dataclass
class LocalModifier:
    """One slider of target.json. Value in [-1,1]: <0 loads ``negative``, >0 ``positive``.

    ``negative`` is None for one-sided sliders (value in [0,1], e.g. head-oval). ``declared`` is
    False when the pair was inferred from the target names because the category has no
    "opposites" entry (only eye-eyefold-concave-convex).
    """

    name: str                 #: e.g. "l-lowerarm-scale-depth-decr|incr" or "head-oval"
    group: str                #: target.json group ("arms", "nose", ...)
    category: str             #: category name in target.json
    side: str                 #: "left" | "right" | "unsided"
    negative: Optional[str]   #: relative path of the negative target, or None
    positive: str             #: relative path of the positive target
    declared: bool = True

    @property
    def paired(self) -> bool:
        return self.negative is not None


def _path(group: str, target: str) -> str:
    return f"{TARGETS_DIR}/{group}/{target}.target.gz"


def parse_target_catalogue(data: dict) -> list:
    """Turn target.json into :class:`LocalModifier` rows (sided categories give a left and a
    right modifier). Order: json order of groups, categories, then left, right, unsided."""
    mods = []
    for group, gdata in data.items():
        for cat in gdata.get("categories", []):
            cname = cat["name"]
            sided = bool(cat.get("has_left_and_right"))
            sides = ("left", "right") if sided else ("unsided",)
            opp = cat.get("opposites")
            for side in sides:
                if opp is not None:
                    neg, pos = opp.get(f"negative-{side}", ""), opp.get(f"positive-{side}", "")
                    if not pos and neg:  # never seen; keep the slider usable
                        neg, pos = "", neg
                    if not pos:
                        continue
                    declared = True
                else:
                    pre = {"left": "l-", "right": "r-", "unsided": ""}[side]
                    mine = [t for t in cat["targets"] if not sided or t.startswith(pre)]
                    neg, pos, declared = "", "", False
                    if len(mine) == 1:
                        pos = mine[0]
                    elif len(mine) == 2:
                        # name "<base>-<neg>-<pos>", targets "<side>-<base>-<neg|pos>"
                        words = cname.split("-")
                        for t in mine:
                            if t.endswith("-" + words[-1]):
                                pos = t
                            elif t.endswith("-" + words[-2]):
                                neg = t
                    if not pos:
                        raise AssetError(f"target.json {group}/{cname}: cannot tell the "
                                         f"targets {mine} apart")
                label = (pos if not neg else
                         f"{neg}|{pos[len(_common_prefix(neg, pos)):]}")
                mods.append(LocalModifier(name=label, group=group, category=cname, side=side,
                                          negative=_path(group, neg) if neg else None,
                                          positive=_path(group, pos), declared=declared))
    return mods


def _common_prefix(a: str, b: str) -> str:
    i = 0
    while i < min(len(a), len(b)) and a[i] == b[i]:
        i += 1
    return a[: a.rfind("-", 0, i + 1) + 1] if "-" in a[:i + 1] else a[:i]


def load_local_modifiers(source: AssetSource, groups: Optional[tuple] = None,
                         paired_only: bool = False, declared_only: bool = False) -> list:
    """Local modifiers from target.json, optionally restricted to some groups.

    ``declared_only`` keeps the pairs that target.json lists under "opposites" (259 in total);
    ``paired_only`` keeps two-sided sliders (adds the inferred eyefold pair: 261).
    """
    mods = parse_target_catalogue(source.read_json(TARGET_JSON))
    if groups is not None:
        mods = [m for m in mods if m.group in groups]
    if paired_only:
        mods = [m for m in mods if m.paired]
    if declared_only:
        mods = [m for m in mods if m.declared and m.paired]
    return mods

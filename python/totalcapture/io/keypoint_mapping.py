"""Keypoint mapping tables (data_schema/mappings/<name>.json): another tool's layout on one of ours.

    m = load_keypoint_mapping("openpose_coco18")        # COCO18 -> coco19
    coco19 = m.map_array(coco18_array)                   # (18, C) -> (19, C), NaN where unmapped
    idx = m.target_index_of_name("RHip")                 # by source name, for marker files (TRC)
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Optional

import numpy as np

from ..keypoints.regressors import load_convention
from ..schemas import schema_dir, validate
from .text_files import read_json

SCHEMA = "keypoint_mapping"


@lru_cache(maxsize=None)
def convention_names(convention: str) -> tuple[str, ...]:
    """Keypoint names of a convention, in its order (from data_schema/conventions/)."""
    return tuple(k["name"] for k in load_convention(convention)["keypoints"])


def convention_size(convention: str) -> int:
    return len(convention_names(convention))


@dataclass(frozen=True)
class KeypointMapping:
    name: str
    target: str                               # target convention
    source_names: tuple[str, ...]             # the source tool's names, table order
    source_index: tuple[Optional[int], ...]   # position in the source array (None: name-only table)
    target_index: tuple[Optional[int], ...]   # position in the target convention (None: no such point)

    @property
    def target_size(self) -> int:
        return convention_size(self.target)

    @property
    def source_size(self) -> int:
        """Length of the source array: one past the largest source index."""
        if any(i is None for i in self.source_index):
            raise ValueError(f"keypoint mapping {self.name!r} has no source indices (it maps by name)")
        return max(self.source_index) + 1

    def target_index_of_name(self, source_name: str) -> Optional[int]:
        """Target index of a source keypoint by its name; None when it has no target point.
        Raises ValueError for a name the table does not list."""
        try:
            return self.target_index[self.source_names.index(source_name)]
        except ValueError:
            raise ValueError(f"keypoint mapping {self.name!r}: no source keypoint named {source_name!r}; "
                             f"known: {', '.join(self.source_names)}") from None

    def map_array(self, source: np.ndarray) -> np.ndarray:
        """(S, C) array in the source layout -> (target_size, C), NaN rows for unmapped targets."""
        source = np.asarray(source, dtype=np.float64)
        if source.ndim != 2 or source.shape[0] != self.source_size:
            raise ValueError(f"keypoint mapping {self.name!r}: expected a ({self.source_size}, C) array, "
                             f"got shape {source.shape}")
        out = np.full((self.target_size, source.shape[1]), np.nan)
        for s, t in zip(self.source_index, self.target_index):
            if t is not None:
                out[t] = source[s]
        return out


@lru_cache(maxsize=None)
def load_keypoint_mapping(name: str) -> KeypointMapping:
    """The mapping table data_schema/mappings/<name>.json, validated and checked against its target."""
    path = schema_dir() / "mappings" / f"{name}.json"
    if not path.is_file():
        known = sorted(p.stem for p in path.parent.glob("*.json"))
        raise ValueError(f"unknown keypoint mapping {name!r}; known: {', '.join(known)}")
    data = read_json(path)
    validate(data, SCHEMA, str(path))
    if data["name"] != name:
        raise ValueError(f"{path}: name: {data['name']!r} does not match the file name")
    targets = convention_names(data["target"])
    entries = data["keypoints"]
    names = [e["name"] for e in entries]
    if len(set(names)) != len(names):
        raise ValueError(f"{path}: keypoints: a source name appears twice")
    has_index = ["index" in e for e in entries]
    if any(has_index) and not all(has_index):
        raise ValueError(f"{path}: keypoints: give every entry an index, or none")
    source_index = tuple(e.get("index") for e in entries)
    if all(has_index) and len(set(source_index)) != len(source_index):
        raise ValueError(f"{path}: keypoints/index: a source index appears twice")
    target_index = []
    for i, e in enumerate(entries):
        if e["target"] is None:
            target_index.append(None)
        elif e["target"] not in targets:
            raise ValueError(f"{path}: keypoints/{i}/target: {e['target']!r} is not a keypoint of "
                             f"{data['target']}")
        else:
            target_index.append(targets.index(e["target"]))
    used = [t for t in target_index if t is not None]
    if len(set(used)) != len(used):
        raise ValueError(f"{path}: keypoints: two source keypoints map to the same target")
    return KeypointMapping(name=name, target=data["target"], source_names=tuple(names),
                           source_index=source_index, target_index=tuple(target_index))

"""Keypoint conventions (JSON tables in data_schema/conventions/) and their sparse regressors.

    names = list_conventions()                    # ['body25', 'body25b', 'coco19', ...]
    table = load_convention("face70")             # validated dict
    indptr, vertex_ids, weights = build_keypoint_regressor("body25")
    kp = apply_regressor((indptr, vertex_ids, weights), vertices)   # (K, 3)

Regressor rows are CSR over base-mesh vertex ids (hm08, 0..19157: skin < 13380, eyeball helper
ids 14598..14741 for the pupils) and sum to 1. Joint keypoints use the fitted joint regressors in
``joint_regressors.json``; surface keypoints use their table weights.
"""
from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..schemas import schema_dir

SCHEMA = "keypoint_convention"
JOINT_REGRESSORS = "joint_regressors"
GROUPS = "groups"
_DEFS = {JOINT_REGRESSORS: "joint_regressors", GROUPS: "keypoint_groups"}   # the tables that are no convention


def conventions_dir() -> Path:
    return schema_dir() / "conventions"


@lru_cache(maxsize=None)
def _schema() -> dict:
    with open(schema_dir() / f"{SCHEMA}.schema.json", encoding="utf-8") as f:
        return json.load(f)


def _validate(instance, defname: str, where: str) -> None:
    import jsonschema
    s = _schema()
    schema = s if defname == "convention" else {"$defs": s["$defs"], "$ref": f"#/$defs/{defname}"}
    errors = sorted(jsonschema.Draft202012Validator(schema).iter_errors(instance),
                    key=lambda e: list(e.absolute_path))
    if errors:
        field = "/".join(str(p) for p in errors[0].absolute_path) or "(top level)"
        raise ValueError(f"{where}: {field}: {errors[0].message}")


def list_conventions() -> list:
    """Names of the committed conventions (the table files other than the joint regressors and groups)."""
    return sorted(p.stem for p in conventions_dir().glob("*.json") if p.stem not in _DEFS)


@lru_cache(maxsize=None)
def _load(name: str) -> dict:
    path = conventions_dir() / f"{name}.json"
    with open(path, encoding="utf-8") as f:
        data = json.load(f)
    _validate(data, _DEFS.get(name, "convention"), str(path))
    if name not in _DEFS:
        if data["name"] != name or data["num_keypoints"] != len(data["keypoints"]):
            raise ValueError(f"{path}: name or num_keypoints does not match the file")
        if [k["index"] for k in data["keypoints"]] != list(range(len(data["keypoints"]))):
            raise ValueError(f"{path}: keypoints/index: must be 0..{len(data['keypoints']) - 1}")
        torso = [k["index"] for k in data["keypoints"] if k.get("torso")]
        if torso and data["group"] != "body":
            raise ValueError(f"{path}: keypoints/{torso[0]}/torso: only body conventions have torso points")
    return data


def load_convention(name: str) -> dict:
    """The convention table (validated against keypoint_convention.schema.json)."""
    known = list_conventions()
    if name not in known:
        raise ValueError(f"unknown keypoint convention {name!r}; known: {', '.join(known)}")
    return json.loads(json.dumps(_load(name)))  # a copy the caller may modify


def load_joint_regressors() -> dict:
    return _load(JOINT_REGRESSORS)


def load_keypoint_groups() -> dict:
    """groups.json: group name (body, hands, face) -> what is known of it (`extent_m`)."""
    return _load(GROUPS)["groups"]


def _row(defn: dict, joints: dict) -> tuple:
    if "joint" in defn:
        j = joints[defn["joint"]]
        return j["vertices"], j["weights"]
    if "mean_of_joints" in defn:
        names = defn["mean_of_joints"]
        acc: dict = {}
        for n in names:
            for v, w in zip(joints[n]["vertices"], joints[n]["weights"]):
                acc[v] = acc.get(v, 0.0) + w / len(names)
        ids = sorted(acc)
        return ids, [acc[i] for i in ids]
    if "vertex" in defn:
        return [defn["vertex"]], [1.0]
    s = defn["surface"]
    return s["vertices"], s["weights"]


def build_keypoint_regressor(convention_name: str, assets_ctx_or_source=None) -> tuple:
    """(indptr (K+1,) i8, vertex_ids (nnz,) i4 base-mesh ids, weights (nnz,) f8), rows sum to 1.

    Deterministic (read from the committed tables). ``assets_ctx_or_source`` is accepted for API
    symmetry and not needed: the tables already hold the fitted weights.
    """
    table = load_convention(convention_name)
    joints = load_joint_regressors()["joints"]
    indptr, ids, wts = [0], [], []
    for kp in table["keypoints"]:
        v, w = _row(kp["definition"], joints)
        w = np.asarray(w, dtype=np.float64)
        ids.extend(int(i) for i in v)
        wts.extend((w / w.sum()).tolist())
        indptr.append(len(ids))
    return (np.asarray(indptr, dtype=np.int64), np.asarray(ids, dtype=np.int32),
            np.asarray(wts, dtype=np.float64))


def apply_regressor(regressor: tuple, vertices: np.ndarray) -> np.ndarray:
    """(K, 3) keypoints from (V, 3) base-topology vertices (V >= the largest id used)."""
    indptr, ids, w = regressor
    x = np.asarray(vertices, dtype=np.float64)[ids] * w[:, None]
    return np.add.reduceat(x, indptr[:-1], axis=0)

"""Shared fixtures: a small random skinned model and (when the assets can be had) the real parts."""
from __future__ import annotations

import os

os.environ["TOTALCAPTURE_CHECK_WRITES"] = "1"   # every file we write is validated against its schema (schemas.validate_written)


import numpy as np
import pytest

from totalcapture.model.part_model import PartModel


def make_random_model(seed: int = 0, n: int = 120, j: int = 7, k: int = 4, e: int = 3) -> PartModel:
    rng = np.random.default_rng(seed)
    parents = np.array([-1] + [int(rng.integers(0, i)) for i in range(1, j)], dtype=np.int32)
    joints = rng.normal(scale=0.3, size=(j, 3))
    verts = rng.normal(scale=0.4, size=(n, 3))
    indptr, jidx, wts = [0], [], []
    for _ in range(n):
        m = int(rng.integers(1, 5))
        ids = rng.choice(j, size=m, replace=False)
        w = rng.random(m) + 0.1
        jidx += list(ids)
        wts += list(w / w.sum())
        indptr.append(len(jidx))
    faces = rng.integers(0, n, size=(2 * n, 3))
    return PartModel(
        name="random", vertices=verts, faces=faces.astype(np.int32),
        joint_names=[f"j{i}" for i in range(j)], parents=parents, joints=joints,
        skin_indptr=np.array(indptr, np.int32), skin_joints=np.array(jidx, np.int32),
        skin_weights=np.array(wts), identity_basis=rng.normal(scale=0.01, size=(n, 3, k)),
        identity_joint_basis=rng.normal(scale=0.01, size=(j, 3, k)),
        expression_basis=rng.normal(scale=0.01, size=(n, 3, e)),
        expression_names=[f"e{i}" for i in range(e)],
        metadata={"kind": "part", "source": {"assets": "random test model", "licence": "CC0-1.0"},
                  "generator": "tests"},
    )


@pytest.fixture
def random_model() -> PartModel:
    return make_random_model()


@pytest.fixture(scope="session")
def real_models():
    """The four built part models (built once, cached). Skips only when the assets are unobtainable."""
    from totalcapture.assets.source import AssetError
    from totalcapture.model.builder.build import build_models
    try:
        paths = build_models(progress=False)
    except AssetError as e:  # offline and no wheel given
        pytest.skip(f"MakeHuman assets unavailable: {e}")
    return {name: PartModel.load(p) for name, p in paths.items() if name != "frank"}


@pytest.fixture(scope="session")
def frank(real_models):
    """The stitched model (built with the parts, cached); one instance for every test module."""
    from totalcapture.model.builder.build import build_models
    from totalcapture.model.frank_model import FrankModel
    return FrankModel.load(build_models(progress=False)["frank"])


@pytest.fixture(scope="session")
def ctx():
    """The MakeHuman assets (an AssetContext). Skips only when they are unobtainable."""
    from totalcapture.assets.source import AssetError, open_assets
    from totalcapture.model.builder.asset_context import AssetContext
    try:
        return AssetContext(open_assets())
    except AssetError as e:
        pytest.skip(f"MakeHuman assets unavailable: {e}")

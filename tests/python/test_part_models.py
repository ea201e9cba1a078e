"""Acceptance checks of the four part models built from the MakeHuman assets (issue 2)."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from totalcapture import PartModel

EXPECTED = {  # name: (vertices, joints, seam ring)
    "body": (13380, 22, 0), "face": (4706, 5, 42), "left_hand": (1609, 16, 20),
    "right_hand": (1609, 16, 20),
}


def random_params(model: PartModel, rng, scale=0.4):
    return (rng.normal(scale=scale, size=(model.num_joints, 3)), rng.normal(size=model.num_identity),
            rng.uniform(0, 1, size=model.num_expressions), rng.normal(scale=0.5, size=3))


@pytest.mark.parametrize("name", list(EXPECTED))
def test_part_sizes(real_models, name):
    m = real_models[name]
    n, j, seam = EXPECTED[name]
    assert (m.num_vertices, m.num_joints) == (n, j)
    assert len(m.extra_arrays.get("seam_vertex_ids", [])) == seam
    assert m.metadata["source"]["licence"] == "CC0-1.0"
    assert np.diff(m.skin_indptr).max() <= 8


def test_face_has_the_52_expression_units(real_models):
    face = real_models["face"]
    assert face.num_expressions == 52 and "jawOpen" in face.expression_names
    jaw = face.forward(expression=np.eye(52)[face.expression_names.index("jawOpen")])
    moved = jaw - face.vertices
    assert moved[:, 2].min() < -0.02        # the chin drops by centimetres
    assert np.abs(moved).max() < 0.1


@pytest.mark.parametrize("name", list(EXPECTED))
def test_rest_pose_reproduces_template(real_models, name):
    m = real_models[name]
    np.testing.assert_allclose(m.forward(), m.vertices, atol=1e-6, rtol=0)
    np.testing.assert_allclose(m.forward_numpy(), m.vertices, atol=1e-6, rtol=0)


@pytest.mark.parametrize("name", list(EXPECTED))
def test_python_and_cpp_forward_agree(real_models, name):
    m = real_models[name]
    rng = np.random.default_rng(3)
    for _ in range(3):
        args = random_params(m, rng)
        np.testing.assert_allclose(m.forward(*args), m.forward_numpy(*args), atol=1e-9, rtol=0)
        np.testing.assert_allclose(m.forward(*args, threads=2), m.forward(*args), atol=0, rtol=0)


def test_hands_mirror_each_other(real_models):
    left, right = real_models["left_hand"], real_models["right_hand"]
    s = np.array([-1.0, 1.0, 1.0])
    np.testing.assert_allclose(right.vertices, left.vertices * s, atol=1e-5, rtol=0)
    rng = np.random.default_rng(5)
    for _ in range(5):
        pose, ident, _, trans = random_params(left, rng)
        # Reflecting x -> -x turns an angle-axis (x, y, z) into (x, -y, -z).
        mirrored = pose * np.array([1.0, -1.0, -1.0])
        vl = left.forward(pose, ident, None, trans)
        vr = right.forward(mirrored, ident, None, trans * s)
        np.testing.assert_allclose(vr, vl * s, atol=1e-5, rtol=0)


def test_right_hand_is_the_assets_right_hand(real_models):
    """The mirrored right hand sits where the assets' right hand is (the mesh is symmetric)."""
    from totalcapture.assets.mirror import load_mirror
    from totalcapture.assets.source import open_assets
    right = real_models["right_hand"]
    with open_assets() as src:
        mirror = load_mirror(src)
    left_ids = real_models["left_hand"].extra_arrays["source_vertex_ids"]
    np.testing.assert_array_equal(right.extra_arrays["source_vertex_ids"], mirror.index[left_ids])


@pytest.mark.parametrize("name, bound_m", [("body", 1e-3), ("left_hand", 1e-4), ("face", 5e-4)])
def test_identity_pca_on_heldout_people(real_models, name, bound_m):
    """200 people the PCA never saw (a seed the builder does not use), projected on the basis."""
    from totalcapture.assets.source import open_assets
    from totalcapture.model.builder.asset_context import AssetContext
    from totalcapture.model.builder.identity_pca import IdentityPCA
    from totalcapture.model.builder.options import BuildOptions
    from totalcapture.model.builder.part_builder import bone_folding, part_samples
    from totalcapture.model.builder.part_specs import BODY, FACE, LEFT_HAND
    spec = {"body": BODY, "face": FACE, "left_hand": LEFT_HAND}[name]
    m = real_models[name]
    with open_assets() as src:
        ctx = AssetContext(src)
        bones, _ = bone_folding(ctx.rig(spec.rig), spec)
        v, j = part_samples(ctx, spec, BuildOptions(), 200, 424242,
                            m.extra_arrays["source_vertex_ids"].astype(np.int64), bones)
    pca = IdentityPCA(m.vertices, m.joints, m.identity_basis, m.identity_joint_basis,
                      np.zeros(m.num_identity), np.ones(m.num_identity))
    err = pca.mean_vertex_error(v, j)
    print(f"{name}: K={m.num_identity}, held-out mean vertex error {err.mean() * 1e3:.4f} mm")
    assert err.mean() <= bound_m


def test_model_info_command(real_models, tmp_path):
    from totalcapture.model.builder.build import build_models
    path = build_models(progress=False)["body"]
    out = subprocess.run([sys.executable, "-m", "totalcapture.cli", "model", "info", str(path)],
                         capture_output=True, text=True, check=True).stdout
    assert "vertices 13380" in out and "joints 22" in out and "CC0-1.0" in out


def test_cpp_reader_matches_python_reader(real_models):
    from totalcapture import _core
    from totalcapture.io.model_file import read_model_file
    from totalcapture.model.builder.build import build_models
    path = build_models(progress=False)["face"]
    _, py_arrays = read_model_file(path)
    cpp = _core.load_model_file(str(path))
    for name in ("vertices", "faces", "parents", "joints", "skin_weights", "identity_basis",
                 "expression_basis"):
        np.testing.assert_array_equal(np.asarray(cpp[name]), py_arrays[name])


def test_build_refuses_a_folder_holding_another_build(real_models, tmp_path):
    import json
    from totalcapture.model.builder.build import REPORT, build_models
    from totalcapture.model.builder.options import BuildOptions
    (tmp_path / REPORT).write_text(json.dumps({"options": BuildOptions(identity_body=7).as_dict(),
                                               "assets": {"sha256": "x"}}))
    with pytest.raises(ValueError, match="other options"):
        build_models(out_dir=tmp_path, progress=False)


def test_bad_build_options_are_named():
    from totalcapture.model.builder.options import BuildOptions
    with pytest.raises(ValueError, match="identity_face"):
        BuildOptions(identity_face=0)
    with pytest.raises(ValueError, match="samples"):
        BuildOptions(identity_body=50, samples=40)


def test_models_pickle_for_process_pools(real_models):
    import pickle
    hand = real_models["left_hand"]
    hand.forward()                      # builds the C++ model inside
    back = pickle.loads(pickle.dumps(hand))
    np.testing.assert_array_equal(back.forward(), hand.forward())


def test_large_vertex_ids_are_refused_not_wrapped(real_models):
    with pytest.raises(ValueError, match="vertex_ids"):
        real_models["left_hand"].forward(vertex_ids=np.array([2**32 + 5]))
    with pytest.raises(ValueError, match="threads"):
        real_models["left_hand"].forward(threads=1.5)

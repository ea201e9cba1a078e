"""The stitched model Frank: layout, C++ against numpy, analytic Jacobian, seams at rest."""
from __future__ import annotations

import numpy as np
import pytest

from totalcapture import ModelFileError, PartModel


@pytest.fixture(scope="module")
def frank_pair(real_models):
    from totalcapture import _core
    from totalcapture.model.builder.build import build_models
    from totalcapture.model.frank_model import FrankModel
    path = build_models(progress=False)["frank"]
    return FrankModel.load(path), _core.FrankModel.load(str(path)), path


def test_layout_and_sizes(frank_pair):
    py, cpp, _ = frank_pair
    names = [b["name"] for b in py.blocks]
    assert names == ["translation", "body_pose", "body_identity", "face_pose", "face_identity",
                     "expression", "left_hand_pose", "right_hand_pose", "hand_identity"]
    assert py.num_params == cpp.num_params == 3 + 66 + 20 + 9 + 150 + 52 + 45 + 45 + 20
    assert py.num_vertices == cpp.num_unified == 13380 + 506
    assert [(n, o, s) for n, o, s in cpp.blocks] == [(b["name"], b["offset"], b["size"]) for b in py.blocks]
    rows = np.add.reduceat(py.blend_weights, py.blend_indptr[:-1])
    np.testing.assert_allclose(rows, 1.0, atol=1e-12)


def test_cpp_and_numpy_forward_agree(frank_pair):
    py, cpp, _ = frank_pair
    rng = np.random.default_rng(7)
    for _ in range(3):
        x = rng.normal(scale=0.3, size=py.num_params)
        np.testing.assert_allclose(cpp.forward(x), py.forward(x, reference=True), atol=1e-9, rtol=0)


def test_forward_keeps_the_identity_blend_only_for_the_same_identity(frank_pair):
    # The C++ model keeps each part's identity-shaped rest vertices while the identity stays the
    # same (tracking): subsets, other identities in between and new poses must not leak through.
    from totalcapture import _core
    py, cpp, path = frank_pair
    rng = np.random.default_rng(8)
    a, b = rng.normal(scale=0.3, size=(2, py.num_params))
    ids = rng.choice(cpp.num_unified, 300).astype(np.int32)
    first = cpp.forward(a, ids)                      # part of the mesh at identity a...
    np.testing.assert_allclose(cpp.forward(a), py.forward(a, reference=True), atol=1e-9, rtol=0)  # ...then all
    other = _core.FrankModel.load(str(path))         # another instance: its own cache entries
    np.testing.assert_allclose(other.forward(a), py.forward(a, reference=True), atol=1e-9, rtol=0)
    cpp.forward(b)                                   # all of it at identity b
    posed = a.copy()
    for name in ("body_pose", "left_hand_pose", "expression"):
        posed[py.block(name)] = rng.normal(scale=0.3, size=py.block(name).stop - py.block(name).start)
    for x in (a, posed, a):                          # identity a again: new pose, then a itself
        np.testing.assert_allclose(cpp.forward(x), py.forward(x, reference=True), atol=1e-9, rtol=0)
    assert np.array_equal(cpp.forward(a, ids), first)


def test_seams_close_at_rest_and_parts_follow_the_body(frank_pair):
    py, _, _ = frank_pair
    gaps = py.seam_gaps(py.zero_params())
    for name, g in gaps.items():
        assert g.mean() < 1.5e-3, (name, g.mean())
    # Turning the body's head turns the face with it: nose tip moves, seam stays closed.
    x = py.zero_params()
    head = py.parts["body"].joint_names.index("head")
    x[py.block("body_pose")][3 * head: 3 * head + 3] = [0.0, 0.0, 0.6]
    assert py.seam_gaps(x)["face"].mean() < 3e-3
    hand = py.parts["body"].joint_names.index("lowerarm_l")
    x[py.block("body_pose")][3 * hand: 3 * hand + 3] = [0.0, 0.0, -1.2]
    assert py.seam_gaps(x)["left_hand"].mean() < 3e-3


def test_the_models_own_people_close_their_seams(frank_pair, ctx):
    """A sampled person's body, face and hands meet at rest: no part's local shape modifier moves
    its seam ring (neck length or hand translation did, by 10-15 mm, and every fit then paid to
    close a gap the ground truth itself had)."""
    from totalcapture.model.builder.part_builder import local_sampler
    from totalcapture.model.builder.part_specs import FACE, LEFT_HAND
    from totalcapture.model.builder.options import BuildOptions
    from totalcapture.synthetic.frames import person_identity
    py, _, _ = frank_pair
    names = {m.name for spec in (FACE, LEFT_HAND) for m in local_sampler(ctx, spec, BuildOptions()).modifiers}
    assert "neck-scale-vert-decr|incr" not in names and "l-hand-trans-in|out" not in names
    assert "nose-scale-vert-decr|incr" in names and "l-hand-fingers-length-decr|incr" in names
    for seed in range(3):
        ident = person_identity(py, ctx, seed)
        x = py.zero_params()
        x[py.block("body_identity")] = ident["body"]
        x[py.block("face_identity")] = ident["face"]
        x[py.block("hand_identity")] = ident["left_hand"]
        for name, g in py.seam_gaps(x).items():
            assert g.mean() < 1.5e-3, (seed, name, g.mean())


def test_jacobian_matches_central_differences(frank_pair):
    py, cpp, _ = frank_pair
    rng = np.random.default_rng(11)
    x = rng.normal(scale=0.25, size=py.num_params)
    ids = np.concatenate([rng.choice(cpp.num_unified, 40), cpp.num_unified + rng.choice(cpp.num_sources, 20),
                          [13380 + 3]]).astype(np.int32)   # unified, raw source, and an eyeball vertex
    _, jac = cpp.forward_with_jacobian(x, ids)
    linear = np.zeros(py.num_params, dtype=bool)          # identity, expression, translation: exact
    for b in py.blocks:
        if not b["name"].endswith("pose"):
            linear[b["offset"]: b["offset"] + b["size"]] = True
    for c in range(py.num_params):
        h = 1e-3 if linear[c] else 1e-6
        d = np.zeros(py.num_params)
        d[c] = h
        num = (cpp.forward(x + d, ids) - cpp.forward(x - d, ids)) / (2 * h)
        err = np.linalg.norm(jac[:, :, c] - num) / max(np.linalg.norm(num), 1e-6)
        assert err < 1e-6, (c, err)


def test_part_loader_refuses_the_stitched_file(frank_pair):
    _, _, path = frank_pair
    with pytest.raises(ModelFileError, match="kind"):
        PartModel.load(path)


def test_cpp_refuses_bad_points_and_params(frank_pair):
    _, cpp, _ = frank_pair
    with pytest.raises(ValueError, match="params"):
        cpp.forward(np.zeros(5))
    with pytest.raises(ValueError, match="params"):
        cpp.forward(np.full(cpp.num_params, np.nan))
    with pytest.raises(ValueError, match="point_ids"):
        cpp.forward(np.zeros(cpp.num_params), np.array([cpp.num_points], dtype=np.int32))


def test_model_info_describes_the_stitched_model(frank_pair):
    import subprocess
    import sys
    _, _, path = frank_pair
    out = subprocess.run([sys.executable, "-m", "totalcapture.cli", "model", "info", str(path)],
                         capture_output=True, text=True, check=True).stdout
    assert "unified vertices 13886" in out and "parameters 410" in out and "face70 70" in out

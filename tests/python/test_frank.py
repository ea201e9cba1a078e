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


def _bent(py, joints: dict[str, list[float]]) -> np.ndarray:
    x = py.zero_params()
    names = py.parts["body"].joint_names
    for joint, angles in joints.items():
        j = names.index(joint)
        x[py.block("body_pose")][3 * j: 3 * j + 3] = angles
    return x


def _rigid_copy(py, path, tmp_path):
    """The same model as stitched before the attachment skin: every part vertex rides rigidly."""
    from totalcapture.io.model_file import read_model_file, write_model_file
    from totalcapture.model.frank_model import FrankModel
    manifest, arrays = read_model_file(path)
    arrays = {k: v for k, v in arrays.items() if ".skin_" not in k or not k.startswith("attach.")}
    out = tmp_path / "rigid.tcm"
    write_model_file(out, {k: v for k, v in manifest.items() if k != "arrays"}, arrays)
    return FrankModel.load(out), out


def test_bent_wrists_and_neck_keep_their_seams_closed(frank_pair, tmp_path):
    """The part's seam ring is skinned like the body's ring it meets (lower arm and hand at the
    wrist, spine and neck at the neck), so bending those joints opens no gap. A part riding
    rigidly on its joint (files stitched before) opens several millimetres."""
    from totalcapture import _core
    py, cpp, path = frank_pair
    x = _bent(py, {"hand_l": [0.0, 0.6, 0.3], "hand_r": [0.5, 0.0, -0.4], "neck_01": [0.5, 0.0, 0.3]})
    gaps = {name: g.mean() for name, g in py.seam_gaps(x).items()}
    # (the face's own skinning shares the head's turn with the neck a little differently)
    assert gaps["left_hand"] < 0.1e-3 and gaps["right_hand"] < 0.1e-3 and gaps["face"] < 1e-3, gaps
    rigid, rigid_path = _rigid_copy(py, path, tmp_path)
    rigid_gaps = {name: g.mean() for name, g in rigid.seam_gaps(x).items()}
    assert all(rigid_gaps[n] > 3 * gaps[n] + 2e-3 for n in gaps), (rigid_gaps, gaps)
    np.testing.assert_allclose(_core.FrankModel.load(str(rigid_path)).forward(x), rigid.forward(x), atol=1e-9, rtol=0)
    np.testing.assert_allclose(cpp.forward(x), py.forward(x), atol=1e-9, rtol=0)
    # Only the vertices near the seam ride on several joints; the rest of each part is rigid.
    for name, (indptr, joints, weights) in py.attach_skin.items():
        several = np.diff(indptr) > 1
        assert 0 < several.sum() < 0.1 * len(several), name


def test_attachment_skin_is_checked_on_load(frank_pair, tmp_path):
    from totalcapture import _core
    errors = (ModelFileError, _core.ModelFileError)
    from totalcapture.io.model_file import read_model_file, write_model_file
    from totalcapture.model.frank_model import FrankModel
    _, _, path = frank_pair
    manifest, arrays = read_model_file(path)
    manifest = {k: v for k, v in manifest.items() if k != "arrays"}
    bad_joint = dict(arrays)
    joints = arrays["attach.left_hand.skin_joints"].copy()
    joints[0] = 14   # thigh_l: not on the left hand's chain
    bad_joint["attach.left_hand.skin_joints"] = joints
    bad_weight = dict(arrays)
    weights = arrays["attach.face.skin_weights"].copy()
    weights[0] += 0.5
    bad_weight["attach.face.skin_weights"] = weights
    for arr, field in ((bad_joint, "attach.left_hand.skin_joints"), (bad_weight, "attach.face.skin_weights")):
        out = tmp_path / "bad.tcm"
        write_model_file(out, manifest, arr)
        with pytest.raises(errors, match=field):
            _core.FrankModel.load(str(out))
        with pytest.raises(ModelFileError, match=field):
            FrankModel.load(out)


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
    riding = [cpp.num_unified + cpp.source_offset(p) + np.nonzero(np.diff(py.attach_skin[n][0]) > 1)[0][:4]
              for p, n in enumerate(("face", "left_hand", "right_hand"), start=1)]   # on several joints
    ids = np.concatenate([rng.choice(cpp.num_unified, 40), cpp.num_unified + rng.choice(cpp.num_sources, 20),
                          [13380 + 3], *riding]).astype(np.int32)   # unified, raw source, an eyeball vertex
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


def test_arm_and_wrist_limits_twist_about_the_bones_and_let_the_elbow_straighten(frank_pair):
    """The arms' limit frames follow their rest bones (MakeHuman's A-pose holds them oblique):
    axis 0 twists the forearm, the upper arm and the hand without moving the wrist, the elbow
    or the middle knuckle, -z flexes the elbow, whose range reaches a straight arm; the right
    side mirrors the left."""
    from totalcapture.model.keypoint_regressors import keypoint_regressors, regress
    py, _, _ = frank_pair
    frames, lo, hi = py.limits["body_pose"]
    names = py.parts["body"].joint_names
    reg = keypoint_regressors(py)["body25"]
    sides = {"l": (5, 6, 7), "r": (2, 3, 4)}     # BODY_25 shoulder, elbow, wrist

    def keypoints(joint: str, axis: int, angle: float) -> np.ndarray:
        j = names.index(joint)
        u = np.zeros(3)
        u[axis] = angle
        x = py.zero_params()
        x[py.block("body_pose")][3 * j: 3 * j + 3] = frames[j] @ u
        return regress(reg, py.forward(x))

    rest = regress(reg, py.forward(py.zero_params()))
    wrists = {}
    for s, (sh, el, wr) in sides.items():
        twisted = keypoints(f"lowerarm_{s}", 0, 0.8)
        assert np.linalg.norm(twisted[wr] - rest[wr]) < 0.003
        assert np.linalg.norm(keypoints(f"lowerarm_{s}", 2, 0.8)[wr] - rest[wr]) > 0.1
        assert np.linalg.norm(keypoints(f"upperarm_{s}", 0, 0.8)[el] - rest[el]) < 0.003
        j = names.index(f"lowerarm_{s}")
        assert lo[j, 2] < 0 < hi[j, 2]
        straight = keypoints(f"lowerarm_{s}", 2, hi[j, 2] - np.radians(5))
        a, b = straight[el] - straight[sh], straight[wr] - straight[el]
        assert np.degrees(np.arccos(a @ b / np.linalg.norm(a) / np.linalg.norm(b))) < 5
        flexed = keypoints(f"lowerarm_{s}", 2, -0.8)
        assert np.linalg.norm(flexed[wr] - rest[sh]) < np.linalg.norm(rest[wr] - rest[sh]) - 0.05
        wrists[s] = flexed[wr]
    np.testing.assert_allclose(wrists["r"] * [-1, 1, 1], wrists["l"], atol=0.005)
    # The wrist twists about the hand (wrist to the middle finger's knuckle, hand21 point 9).
    for s, conv in (("l", "hand21_left"), ("r", "hand21_right")):
        hreg = keypoint_regressors(py)[conv]
        j = names.index(f"hand_{s}")

        def knuckle(axis: int) -> np.ndarray:
            x = py.zero_params()
            x[py.block("body_pose")][3 * j: 3 * j + 3] = frames[j] @ (0.8 * np.eye(3)[axis])
            return regress(hreg, py.forward(x))[9]

        at_rest = regress(hreg, py.forward(py.zero_params()))[9]
        assert np.linalg.norm(knuckle(0) - at_rest) < 0.003
        assert min(np.linalg.norm(knuckle(a) - at_rest) for a in (1, 2)) > 0.03

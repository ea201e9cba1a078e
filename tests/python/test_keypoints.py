"""Keypoint conventions: tables, symmetry, regeneration, joint regressors at rest and posed."""
from __future__ import annotations

import numpy as np
import pytest

from totalcapture.keypoints import (apply_regressor, build_keypoint_regressor, list_conventions,
                                    load_convention, load_joint_regressors)

COUNTS = {"coco19": 19, "body25": 25, "body25b": 25, "mediapipe33": 33, "hand21_left": 21,
          "hand21_right": 21, "face70": 70}
# Bounds (mm) on the mean error per joint over held-out people at rest (20 people, a seed the fit
# never saw) and over random poses (sigma 0.35 rad per joint) of the part models.
FINGER_REST_MM, BODY_REST_MM = 2.0, 12.0
FINGER_POSED_MM, BODY_POSED_MM = 3.0, 16.0
BIG_BODY_JOINTS = ("upperarm", "lowerarm", "thigh", "calf")


def test_conventions_listed_and_counted():
    assert list_conventions() == sorted(COUNTS)
    for name, n in COUNTS.items():
        t = load_convention(name)            # validates against the schema
        assert t["num_keypoints"] == n == len(t["keypoints"])
        assert t["units"] == "metres"


def test_standard_orders_spot_checks():
    names = lambda c: [k["name"] for k in load_convention(c)["keypoints"]]  # noqa: E731
    coco = names("coco19")
    assert coco[:3] == ["neck", "nose", "body_centre"] and coco[3] == "left_shoulder"
    assert coco[9] == "right_shoulder" and coco[15:] == ["left_eye", "left_ear", "right_eye",
                                                         "right_ear"]
    b25 = names("body25")
    assert b25[:9] == ["nose", "neck", "right_shoulder", "right_elbow", "right_wrist",
                       "left_shoulder", "left_elbow", "left_wrist", "mid_hip"]
    assert b25[19:] == ["left_big_toe", "left_small_toe", "left_heel", "right_big_toe",
                        "right_small_toe", "right_heel"]
    b25b = names("body25b")
    assert b25b[:5] == ["nose", "left_eye", "right_eye", "left_ear", "right_ear"]
    assert b25b[17:19] == ["neck", "head_top"]
    mp = names("mediapipe33")
    assert mp[0] == "nose" and mp[11] == "left_shoulder" and mp[32] == "right_foot_index"
    h = names("hand21_left")
    assert h[0] == "wrist" and h[1:5] == ["thumb_cmc", "thumb_mcp", "thumb_ip", "thumb_tip"]
    assert h[5] == "index_mcp" and h[20] == "pinky_tip"
    f = names("face70")
    assert f[8] == "jaw_8" and f[30] == "nose_tip" and f[68:] == ["right_pupil", "left_pupil"]


def test_unknown_convention_lists_known():
    with pytest.raises(ValueError, match="known: body25, body25b, coco19"):
        load_convention("coco18")
    with pytest.raises(ValueError):
        build_keypoint_regressor("nope")


def test_rows_sum_to_one_and_ids_valid():
    for name in COUNTS:
        indptr, ids, w = build_keypoint_regressor(name)
        assert len(indptr) == COUNTS[name] + 1 and indptr[0] == 0 and indptr[-1] == len(ids)
        assert np.all(np.diff(indptr) > 0) and np.all(w > 0)
        np.testing.assert_allclose(np.add.reduceat(w, indptr[:-1]), 1.0, atol=1e-12)
        eyeball = (ids >= 14598) & (ids <= 14741)
        assert np.all((ids < 13380) | eyeball), name
        assert build_keypoint_regressor(name)[1].tolist() == ids.tolist()  # deterministic


def _rows(name):
    indptr, ids, w = build_keypoint_regressor(name)
    return [dict(zip(ids[a:b].tolist(), w[a:b].tolist())) for a, b in zip(indptr[:-1], indptr[1:])]


def test_left_right_symmetry(ctx):
    mirror, side = ctx.mirror.index, ctx.mirror.side
    V = ctx.mesh.vertices

    def mirrored(row):
        return {int(mirror[v]): w for v, w in row.items()}

    for name in COUNTS:
        table, rows = load_convention(name), _rows(name)
        for kp, row in zip(table["keypoints"], rows):
            if "mirror" in kp:
                other = rows[kp["mirror"]]
                assert table["keypoints"][kp["mirror"]]["mirror"] == kp["index"]
                assert mirrored(row).keys() == other.keys(), (name, kp["name"])
                for v, w in mirrored(row).items():
                    assert abs(w - other[v]) < 1e-9, (name, kp["name"])
            elif kp["side"] == "middle" and "mean_of_joints" not in kp["definition"]:
                assert all(side[v] == "m" for v in row), (name, kp["name"])
            p = sum(w * V[v] for v, w in row.items())
            if kp["side"] == "left":
                assert p[0] > 0, (name, kp["name"])
            elif kp["side"] == "right":
                assert p[0] < 0, (name, kp["name"])
    left, right = _rows("hand21_left"), _rows("hand21_right")
    for a, b in zip(left, right):
        assert mirrored(a).keys() == b.keys()


def test_regenerating_reproduces_committed_tables(ctx):
    from totalcapture.keypoints.generate import convention_table, dumps
    from totalcapture.keypoints.layouts import LAYOUTS
    from totalcapture.keypoints.regressors import conventions_dir
    from totalcapture.keypoints.surface_points import all_points
    points = all_points(ctx)
    for name in LAYOUTS:
        committed = (conventions_dir() / f"{name}.json").read_text(encoding="utf-8")
        assert dumps(convention_table(name, points)) == committed, name


def _joint_errors(jr, vertices, joints, rig):
    out = {}
    for bone, row in jr.items():
        pred = np.einsum("s,psc->pc", np.asarray(row["weights"]), vertices[:, row["vertices"]])
        out[bone] = np.linalg.norm(pred - joints[:, rig.index(bone)], axis=1) * 1e3
    return out


def test_joint_regressors_reproduce_rig_on_heldout_people(ctx):
    from totalcapture.keypoints.joint_fit import people
    rig = ctx.rig("game_engine")
    test = people(ctx, 20, seed=3999)     # neither the training (3101) nor the report (3102) stream
    joints = np.stack([rig.head_regressor.apply(v) for v in test])
    jr = load_joint_regressors()["joints"]
    errs = _joint_errors(jr, test, joints, rig)
    for bone, e in errs.items():
        bound = BODY_REST_MM if bone.startswith(BIG_BODY_JOINTS) else FINGER_REST_MM
        if bone.startswith(("hand_", "foot_")):
            bound = 4.0
        assert e.mean() <= bound, (bone, e.mean())
    # and the convention rows use exactly those regressors
    kp = apply_regressor(build_keypoint_regressor("hand21_left"), test[0])
    np.testing.assert_allclose(kp[0], sum(w * test[0][v] for v, w in
                                          zip(jr["hand_l"]["vertices"], jr["hand_l"]["weights"])))


def test_joint_regressors_follow_posed_part_models(real_models):
    jr = load_joint_regressors()["joints"]
    rng = np.random.default_rng(7)
    for part in ("body", "left_hand", "right_hand"):
        m = real_models[part]
        where = {int(v): i for i, v in enumerate(m.extra_arrays["source_vertex_ids"])}
        for _ in range(6):
            pose = rng.normal(scale=0.35, size=(m.num_joints, 3))
            pose[0] = 0.0
            ident = rng.normal(size=m.num_identity)
            v = m.forward(pose, identity=ident)
            J = m.joint_positions(pose, identity=ident)
            for j, bone in enumerate(m.joint_names):
                row = jr.get(bone)
                if row is None or not all(i in where for i in row["vertices"]):
                    continue
                pred = np.asarray(row["weights"]) @ v[[where[i] for i in row["vertices"]]]
                err = np.linalg.norm(pred - J[j]) * 1e3
                bound = 3 * (BODY_POSED_MM if bone.startswith(BIG_BODY_JOINTS)
                             else FINGER_POSED_MM)   # per sample; means are checked below
                assert err <= bound, (part, bone, err)


def test_joint_regressors_posed_mean(real_models):
    jr = load_joint_regressors()["joints"]
    rng = np.random.default_rng(11)
    m = real_models["body"]
    errs: dict = {}
    for _ in range(10):
        pose = rng.normal(scale=0.35, size=(m.num_joints, 3))
        pose[0] = 0.0
        ident = rng.normal(size=m.num_identity)
        v, J = m.forward(pose, identity=ident), m.joint_positions(pose, identity=ident)
        for j, bone in enumerate(m.joint_names):
            if bone in jr:
                row = jr[bone]
                p = np.asarray(row["weights"]) @ v[row["vertices"]]  # body ids = base ids
                errs.setdefault(bone, []).append(np.linalg.norm(p - J[j]) * 1e3)
    for bone, e in errs.items():
        bound = BODY_POSED_MM if bone.startswith(BIG_BODY_JOINTS) else 4.0
        assert np.mean(e) <= bound, (bone, np.mean(e))


def test_refitting_joint_regressors_reproduces_committed(real_models):
    """The joint fit is deterministic: regenerating every table (fit included, ~12 s) changes
    nothing."""
    from totalcapture.keypoints.generate import main
    assert main(["--fit", "--check"]) == 0


def test_groups_and_torso_points_come_from_the_tables():
    from totalcapture.keypoints import group_extent_m, group_of, torso_indices
    assert {c: group_of(c) for c in COUNTS} == {"coco19": "body", "body25": "body", "body25b": "body",
                                                "mediapipe33": "body", "hand21_left": "hands",
                                                "hand21_right": "hands", "face70": "face"}
    names = lambda c: [load_convention(c)["keypoints"][i]["name"] for i in torso_indices(c)]  # noqa: E731
    assert names("body25") == ["neck", "right_shoulder", "left_shoulder", "mid_hip", "right_hip", "left_hip"]
    assert names("coco19") == ["neck", "body_centre", "left_shoulder", "left_hip", "right_shoulder", "right_hip"]
    assert names("body25b") == ["left_shoulder", "right_shoulder", "left_hip", "right_hip", "neck"]
    assert names("mediapipe33") == ["left_shoulder", "right_shoulder", "left_hip", "right_hip"]
    assert not any(torso_indices(c) for c in ("hand21_left", "hand21_right", "face70"))
    assert group_extent_m("body") == (0.25, 3.0) and group_extent_m("face") == (0.03, 0.4)
    with pytest.raises(ValueError, match="group: expected one of body, hands, face, got 'feet'"):
        group_extent_m("feet")

"""Fitting Frank to synthetic frames: accuracy on a few frames, bad input, C++ binary parity.

The full acceptance of issue 3 (100 frames per setting, speed) is not met yet; these tests pin
what holds today so that regressions show (see the issue notes for the measured figures)."""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from totalcapture.fitting import FitError, FitOptions, fit_frame

ALL = ["body25", "hand21_left", "hand21_right", "face70"]


def _errors(frank, frame, result, conventions):
    kp = np.concatenate([np.linalg.norm(result.keypoints[c] - frame.clean[c], axis=1) for c in conventions])
    vert = np.linalg.norm(result.vertices - frame.vertices, axis=1).mean()
    return kp.mean(), vert


def _next_frame(frank, frame, seed):
    """The next frame of a sequence: every joint moved ~2 degrees, 2 cm; fresh noise."""
    from totalcapture.model.keypoint_regressors import keypoint_regressors, regress
    rng = np.random.default_rng(seed)
    x = frame.params.copy()
    for b in frank.blocks:
        if b["name"].endswith("pose"):
            x[frank.block(b["name"])] += rng.normal(scale=np.radians(2), size=b["size"])
    x[frank.block("translation")] += [0.02, 0.0, 0.0]
    regs = keypoint_regressors(frank)
    v = frank.forward(x)
    clean = {c: regress(regs[c], v) for c in ALL}
    kp = {c: np.concatenate([clean[c] + rng.normal(scale={"body25": 0.01, "face70": 0.002}.get(c, 0.005),
                                                     size=clean[c].shape), np.ones((len(clean[c]), 1))], axis=1)
          for c in ALL}
    return kp, clean


def test_noiseless_all_keypoints(frank, ctx):
    from totalcapture.synthetic.frames import make_frame
    errs = []
    for seed in (0, 2):
        f = make_frame(frank, seed, ALL, sigma_m={"body": 0, "hands": 0, "face": 0}, ctx=ctx)
        r = fit_frame(frank, {c: f.keypoints[c] for c in ALL}, FitOptions(all_iterations=150))
        errs.append(_errors(frank, f, r, ALL))
    mpjpe, vert = np.mean(errs, axis=0)
    print(f"noiseless: MPJPE {mpjpe * 1e3:.2f} mm, vertex {vert * 1e3:.2f} mm")
    assert mpjpe < 3.5e-3 and vert < 10e-3


def test_warm_start_tracks_the_next_frame_with_the_identity_held(frank, ctx):
    """A warm start (tracking, METHOD.md 5) keeps the previous frame's identities and
    reaches the moved pose in fewer iterations than a cold fit; with the hold off they move."""
    from totalcapture.synthetic.frames import make_frame
    f = make_frame(frank, 4, ALL, missing=0.1, ctx=ctx)
    cold = fit_frame(frank, {c: f.keypoints[c] for c in ALL})
    kp, clean = _next_frame(frank, f, 5)
    warm = fit_frame(frank, kp, FitOptions(warm_start=True), initial=cold.params)
    assert set(warm.iterations) >= {"all"} and warm.iterations["rigid"] == 0 and warm.iterations["body"] == 0
    for name in ("body_identity", "face_identity", "hand_identity"):
        assert np.array_equal(warm.block(frank, name), cold.block(frank, name))
    err = np.concatenate([np.linalg.norm(warm.keypoints[c] - clean[c], axis=1) for c in ALL]).mean()
    # The identity held is the previous frame's fit (10% of its keypoints missing): 6.2 mm here,
    # where a cold fit of these fully seen keypoints reaches 4.7 mm.
    assert err < 6.5e-3
    assert sum(warm.iterations.values()) < sum(cold.iterations.values())
    free = fit_frame(frank, kp, FitOptions(warm_start=True, warm_start_hold_identity=False), initial=cold.params)
    assert not np.array_equal(free.block(frank, "body_identity"), cold.block(frank, "body_identity"))
    # Values Ceres would refuse (and so return the start as the "fit") are refused, named.
    for bad in ({"warm_trust_region_radius": 0.0}, {"warm_function_tolerance": -1.0},
                {"trust_region_radius": float("nan")}, {"seam_pair_step": 0},
                {"warm_loss_widen_to_median": -1.0}, {"warm_widened_iterations": -1},
                {"warm_finish_tolerance": float("inf")}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            fit_frame(frank, kp, FitOptions(warm_start=True, **bad), initial=cold.params)


def test_noisy_all_keypoints_with_missing(frank, ctx):
    from totalcapture.synthetic.frames import make_frame
    errs, face = [], []
    for seed in (0, 3):
        f = make_frame(frank, seed, ALL, missing=0.1, ctx=ctx)
        r = fit_frame(frank, {c: f.keypoints[c] for c in ALL})
        errs.append(_errors(frank, f, r, ALL))
        face.append(np.linalg.norm(r.keypoints["face70"] - f.clean["face70"], axis=1).mean())
        assert sum(r.missing.values()) == sum(int(np.isnan(f.keypoints[c][:, 0]).sum()) for c in ALL)
    mpjpe, vert = np.mean(errs, axis=0)
    print(f"noisy: MPJPE {mpjpe * 1e3:.2f} mm, vertex {vert * 1e3:.2f} mm, face {np.mean(face) * 1e3:.2f} mm")
    assert mpjpe < 10e-3 and vert < 18e-3 and np.mean(face) < 3.5e-3


def test_seams_stay_closed_after_fitting(frank, ctx):
    from totalcapture.synthetic.frames import make_frame
    f = make_frame(frank, 5, ALL, ctx=ctx)
    r = fit_frame(frank, {c: f.keypoints[c] for c in ALL})
    for part, gap in frank.seam_gaps(r.params).items():
        print(part, f"seam gap {gap.mean() * 1e3:.2f} mm")
        assert gap.mean() < 2e-3


def test_a_poorly_foreseen_small_step_does_not_end_the_fit(frank, ctx):
    """Seed 72 (noisy, 10 % missing): the final stage once took a step that gained 0.4 where its
    model promised 30, and stopped on the small gain with the left index finger bent back against
    its limit (fingertip 73 mm off, cost 264 against 125 at the minimum)."""
    from totalcapture.synthetic.frames import make_frame
    f = make_frame(frank, 72, ALL, missing=0.1, ctx=ctx)
    kp = {c: f.keypoints[c] for c in ALL}
    r = fit_frame(frank, kp)
    tight = fit_frame(frank, kp, FitOptions(min_cost_change=0.0, function_tolerance=1e-8))
    cost, best = sum(r.term_costs.values()), sum(tight.term_costs.values())
    print(f"cost {cost:.1f} against {best:.1f} converged")
    assert cost < 1.05 * best
    tips = np.linalg.norm(r.keypoints["hand21_left"][[4, 8, 12, 16, 20]] - f.clean["hand21_left"][[4, 8, 12, 16, 20]], axis=1)
    assert tips.max() < 25e-3


def test_bad_input_is_named(frank):
    n = 25
    good = np.concatenate([np.random.default_rng(0).normal(scale=0.3, size=(n, 3)), np.ones((n, 1))], axis=1)
    with pytest.raises(FitError, match="unknown convention 'body99'.*body25"):
        fit_frame(frank, {"body99": good})
    with pytest.raises(FitError, match="shape"):
        fit_frame(frank, {"body25": good[:10]})
    with pytest.raises(FitError, match="centimetres"):
        fit_frame(frank, {"body25": good * np.array([100, 100, 100, 1])})
    few = good.copy()
    few[2:] = np.nan
    with pytest.raises(FitError, match="too few keypoints to place the body: 2 usable, need 3"):
        fit_frame(frank, {"body25": few})
    nan_inf = good.copy()
    nan_inf[0, 0], nan_inf[1, 2], nan_inf[2, 3] = np.nan, np.inf, 0.0
    r = fit_frame(frank, {"body25": nan_inf}, FitOptions(all_iterations=3, body_iterations=3))
    assert r.missing["body25"] == 3 and np.isnan(r.residuals_m["body25"][:3]).all()


def test_frame_file_round_trip_and_cpp_binary_agree(frank, ctx, tmp_path):
    from totalcapture.io.frame_file import read_frame, write_frame
    from totalcapture.synthetic.frames import make_frame
    f = make_frame(frank, 7, ALL, missing=0.1, ctx=ctx)
    path = tmp_path / "frame.json"
    write_frame(path, f.keypoints, frame=7)
    back = read_frame(path)
    for c in ALL:
        np.testing.assert_array_equal(np.isnan(back[c][:, 0]), np.isnan(f.keypoints[c][:, 0]))
    # Python CLI and the C++ binary give the same parameters on the same file.
    py_out, cpp_out = tmp_path / "py.json", tmp_path / "cpp.json"
    subprocess.run([sys.executable, "-m", "totalcapture.cli", "fit", "--frame", str(path), "--out", str(py_out),
                    "--model", frank.metadata["path"]], check=True, capture_output=True)
    binary = shutil.which("fit_frame") or next(iter(Path(__file__).resolve().parents[2].glob("build/*/fit_frame")), None)
    if binary is None:
        pytest.skip("the C++ fit_frame binary is not built (cmake --build build)")
    subprocess.run([str(binary), "--model", frank.metadata["path"], "--frame", str(path), "--out", str(cpp_out)],
                   check=True, capture_output=True)
    a, b = json.loads(py_out.read_text()), json.loads(cpp_out.read_text())
    for block in a["parameters"]:
        np.testing.assert_allclose(a["parameters"][block], b["parameters"][block], atol=1e-9)


def test_malformed_frame_file_names_the_field(tmp_path):
    from totalcapture.io.frame_file import read_frame
    p = tmp_path / "f.json"
    p.write_text(json.dumps({"format": "totalcapture-frame", "format_version": [1, 0], "units": "inch",
                             "keypoints": {"body25": []}}))
    with pytest.raises(ValueError, match="units"):
        read_frame(p)
    p.write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        read_frame(p)


def test_deterministic_and_exported(frank, ctx):
    import totalcapture
    from totalcapture.synthetic.frames import make_frame
    f = make_frame(frank, 9, ["body25"], missing=0.1, ctx=ctx)
    a = totalcapture.fit_frame(frank, {"body25": f.keypoints["body25"]})
    b = totalcapture.fit_frame(frank, {"body25": f.keypoints["body25"]})
    np.testing.assert_array_equal(a.params, b.params)


def test_result_poses_its_mesh_on_first_use_and_copies_carry_it(frank, ctx):
    """FitResult.vertices is posed on first use (the fitted keypoints come from the solver, equal
    to regressing that mesh); pickled and deep-copied results carry the mesh, a replace() with
    new params poses those, and a result that cannot pose says so."""
    import copy
    import dataclasses
    import pickle
    from totalcapture.model.keypoint_regressors import keypoint_regressors, regress
    from totalcapture.synthetic.frames import make_frame
    f = make_frame(frank, 3, ALL, missing=0.1, ctx=ctx)
    r = fit_frame(frank, {c: f.keypoints[c] for c in ALL})
    assert r._vertices is None
    v = r.vertices
    np.testing.assert_array_equal(v, frank._core_model.forward(r.params))
    regs = keypoint_regressors(frank)
    for c in ALL:
        np.testing.assert_allclose(r.keypoints[c], regress(regs[c], v), atol=1e-12)
        d = np.linalg.norm(r.keypoints[c] - f.keypoints[c][:, :3], axis=1)
        np.testing.assert_allclose(r.residuals_m[c], np.where(np.isnan(f.keypoints[c][:, 0]), np.nan, d), atol=1e-12)
    for c2 in (pickle.loads(pickle.dumps(r)), copy.deepcopy(r)):
        np.testing.assert_array_equal(c2.vertices, v)
        np.testing.assert_array_equal(c2.params, r.params)
    assert "_vertices" in dataclasses.asdict(r)
    moved = dataclasses.replace(r, params=frank.zero_params())
    assert np.abs(moved.vertices - v).max() > 0.05
    with pytest.raises(ValueError, match="no model to pose"):
        dataclasses.replace(pickle.loads(pickle.dumps(r)), params=frank.zero_params()).vertices


def test_keypoint_terms_split_by_their_parameters_give_the_same_fit(frank, ctx):
    """The solver hands Ceres each convention as several residual blocks, keypoints grouped by
    the parameters they depend on (docs/solver.md). Only the normal equations' arithmetic
    changes (summation order), so the fit must agree with one block per convention."""
    from totalcapture.synthetic.frames import make_frame
    f = make_frame(frank, 4, ALL, missing=0.1, ctx=ctx)
    kp = {c: f.keypoints[c] for c in ALL}
    split = fit_frame(frank, kp)
    whole = fit_frame(frank, kp, FitOptions(split_keypoint_terms=False))
    final_split, final_whole = split.stages[-1], whole.stages[-1]
    assert final_split["residual_blocks"] > final_whole["residual_blocks"]
    assert split.term_costs.keys() == whole.term_costs.keys()
    total = sum(whole.term_costs.values())
    assert abs(sum(split.term_costs.values()) - total) < 1e-3 * total
    for c in ALL:
        d = np.abs(split.residuals_m[c] - whole.residuals_m[c])
        assert np.nanmax(d) < 0.5e-3, c                   # same minimum to well under a millimetre


def test_body_is_placed_from_the_other_keypoints_when_the_torso_is_hidden(frank, ctx):
    """Fewer than three torso keypoints seen: the rigid start uses every seen keypoint instead
    of refusing the frame (only fewer than three keypoints in all is a FitError)."""
    from totalcapture.keypoints.groups import torso_indices
    from totalcapture.synthetic.frames import make_frame
    torso = torso_indices("body25")
    errs = []
    for seed in (1, 2, 3):
        f = make_frame(frank, seed, ["body25"], ctx=ctx)
        kp = f.keypoints["body25"].copy()
        kp[torso[2:]] = np.nan
        r = fit_frame(frank, {"body25": kp})
        seen = ~np.isnan(kp[:, 0])
        errs.append(np.linalg.norm(r.keypoints["body25"][seen] - f.clean["body25"][seen], axis=1).mean())
    print("torso hidden, seen keypoints:", np.round(np.array(errs) * 1e3, 1), "mm")
    assert len(torso) > 3 and max(errs) < 0.035      # 11-27 mm (keypoint noise alone: ~16 mm)


def test_body_pose_prior_spreads_with_each_joints_range(frank, ctx):
    """The body pose prior lets each axis of a joint (joint-limit frame) spread by a fraction of
    its range of motion, the root exempt; fraction 0 is the uniform pull. Checked against the
    prior's cost recomputed here at the fitted parameters, with the model's limits and with
    limits in rotated frames, which the limit terms use too."""
    from scipy.spatial.transform import Rotation
    from totalcapture.model.keypoint_regressors import keypoint_regressors
    from totalcapture.synthetic.frames import make_frame
    f = make_frame(frank, 1, ["body25"], missing=0.1, ctx=ctx)
    kp = f.keypoints["body25"]
    indptr, ids, w = keypoint_regressors(frank)["body25"]
    sets = [{"name": "body25", "group": "body", "indptr": indptr, "ids": ids, "weights": w,
             "targets": np.nan_to_num(kp[:, :3]), "confidences": np.where(np.isnan(kp[:, 3]), 0.0, kp[:, 3]),
             "torso": frank.keypoint_info["body25"]["torso"]}]
    frames, lo, hi = frank.limits["body_pose"]
    rotated = np.einsum("jab,jbc->jac", frames, Rotation.random(len(lo), random_state=3).as_matrix())
    core = frank._core_model if getattr(frank, "_core_model", None) else None
    if core is None:
        from totalcapture import _core
        core = _core.FrankModel.load(str(frank.metadata["path"]))
    for fraction, limit_frames in ((0.35, frames), (0.35, rotated), (0.0, frames)):
        o = FitOptions(body_pose_range_fraction=fraction, limits=[("body_pose", limit_frames, lo, hi)])
        r = core.fit(sets, frank.zero_params(), o)
        theta = np.asarray(r["params"])[frank.block("body_pose")].reshape(-1, 3)[1:]
        if fraction > 0:
            u = np.einsum("jab,ja->jb", limit_frames[1:], theta)   # each axis of the limit frame
            expected = 0.5 * np.sum((u / (fraction * (hi[1:] - lo[1:]))) ** 2)
        else:
            expected = 0.5 * np.sum((theta / o.body_pose_sigma_rad) ** 2)
        assert r["term_costs"]["body_pose_prior"] == pytest.approx(expected, rel=1e-9)
    for bad in (dict(body_pose_range_fraction=-1.0), dict(body_pose_sigma_rad=0.0), dict(pose_iterations=-1)):
        with pytest.raises(ValueError, match=next(iter(bad))):
            fit_frame(frank, {"body25": kp}, FitOptions(**bad))


def test_poses_stage_runs_cold_only(frank, ctx):
    """Cold fits refine every pose with the identities held before the final stage; a warm
    start (identities already known) and pose_iterations=0 go without it."""
    from totalcapture.synthetic.frames import make_frame
    f = make_frame(frank, 2, ALL, missing=0.1, ctx=ctx)
    kp = {c: f.keypoints[c] for c in ALL}
    cold = fit_frame(frank, kp)
    names = [s["name"] for s in cold.stages]
    assert names == ["rigid", "body", "poses", "all"] and cold.iterations["poses"] > 0
    warm = fit_frame(frank, kp, FitOptions(warm_start=True), initial=cold.params)
    assert warm.iterations["poses"] == 0 and "skipped" in next(s for s in warm.stages if s["name"] == "poses")["termination"]
    without = fit_frame(frank, kp, FitOptions(pose_iterations=0))
    assert [s["name"] for s in without.stages] == ["rigid", "body", "all"]


def test_warm_start_widens_the_losses_of_parts_that_moved_then_finishes_on_the_stated_ones(frank, ctx):
    """Since the last frame the face and hands moved as wholes by tens of their sigmas, past the
    Cauchy loss's convex range: the warm start's first stage widens each keypoint loss to 1.5x
    its median distance, then warm_finish runs on the stated losses. Fewer iterations than
    without the widening, the same errors, costs reported on the stated losses; a frame that
    did not move widens nothing and skips the finish. (The comparison is with the stated losses
    throughout and their own first trust region, 0.3.)"""
    from totalcapture.synthetic.frames import make_frame
    f = make_frame(frank, 6, ALL, missing=0.1, ctx=ctx)
    cold = fit_frame(frank, {c: f.keypoints[c] for c in ALL})
    kp, clean = _next_frame(frank, f, 7)
    warm = fit_frame(frank, kp, FitOptions(warm_start=True), initial=cold.params)
    stage = {s["name"]: s for s in warm.stages}
    widened = stage["all"]["loss_scale_multipliers"]
    print("widened", widened, "iterations", warm.iterations)
    assert widened["face70"] > 2 and set(widened) <= set(ALL)
    assert not stage["warm_finish"]["skipped"] and stage["warm_finish"]["loss_scale_multipliers"] == {}
    narrow = fit_frame(frank, kp, FitOptions(warm_start=True, warm_loss_widen_to_median=0.0,
                                             warm_trust_region_radius=0.3), initial=cold.params)
    assert [s["name"] for s in narrow.stages if not s["skipped"]] == ["all"]
    assert not any(s["loss_scale_multipliers"] for s in narrow.stages)
    assert sum(warm.iterations.values()) < sum(narrow.iterations.values())
    errs = [np.mean(np.concatenate([np.linalg.norm(r.keypoints[c] - clean[c], axis=1) for c in ALL]))
            for r in (warm, narrow)]
    print(f"warm MPJPE widened {errs[0] * 1e3:.2f} mm, stated losses throughout {errs[1] * 1e3:.2f} mm")
    assert errs[0] < errs[1] + 0.2e-3
    # The reported cost is the stated Cauchy loss (scale 10 sigmas), not the widened one.
    o = FitOptions()
    d = warm.residuals_m["face70"][np.isfinite(warm.residuals_m["face70"])]
    a = o.loss_scale_sigmas * o.face_sigma_m
    stated = 0.5 / o.face_sigma_m ** 2 * np.sum(a * a * np.log1p((d / a) ** 2))
    assert warm.term_costs["face70"] == pytest.approx(stated, rel=1e-6)
    # The hand seams are left out of warm starts (with the identity held their gap cannot move):
    # the rings still meet.
    for part, gap in frank.seam_gaps(warm.params).items():
        assert gap.mean() < 1e-3, (part, gap.mean())
    # The frame just fitted: residuals of a sigma or two widen nothing, and the finish is skipped.
    same = fit_frame(frank, {c: f.keypoints[c] for c in ALL}, FitOptions(warm_start=True), initial=cold.params)
    same_stage = {s["name"]: s for s in same.stages}
    assert same_stage["all"]["loss_scale_multipliers"] == {} and same_stage["warm_finish"]["skipped"]
    # A warm start that still learns the identities widens and finishes the same way.
    learn = fit_frame(frank, kp, FitOptions(warm_start=True, warm_start_hold_identity=False), initial=cold.params)
    assert [s["name"] for s in learn.stages if not s["skipped"]] == ["all", "warm_finish"]


def test_warm_start_pulls_poses_and_expressions_to_the_previous_frame(frank, ctx):
    """Tracking's temporal smoothness (METHOD.md 5): a warm start pulls every joint angle and
    expression to the previous frame's. The expressions, which 70 landmarks do not pin, then
    stop flickering although the true expression did not change; cold fits have no such term."""
    from totalcapture.synthetic.frames import make_frame
    f = make_frame(frank, 4, ALL, missing=0.1, ctx=ctx)
    cold = fit_frame(frank, {c: f.keypoints[c] for c in ALL})
    assert not any(k.startswith("temporal_") for k in cold.term_costs)
    kp, clean = _next_frame(frank, f, 5)
    off = FitOptions(warm_start=True, temporal_pose_sigma_rad=0.0, temporal_expression_sigma=0.0)
    on = FitOptions(warm_start=True, temporal_pose_sigma_rad=0.1, temporal_expression_sigma=0.2)
    free, pulled = (fit_frame(frank, kp, o, initial=cold.params) for o in (off, on))
    assert not any(k.startswith("temporal_") for k in free.term_costs)
    assert {"temporal_body_pose", "temporal_left_hand_pose", "temporal_face_pose", "temporal_expression"} <= set(pulled.term_costs)
    e = frank.block("expression")
    jump_free = np.abs(free.params[e] - cold.params[e]).max()
    jump_pulled = np.abs(pulled.params[e] - cold.params[e]).max()
    assert jump_pulled < 0.6 * jump_free, (jump_free, jump_pulled)
    err = {n: np.concatenate([np.linalg.norm(r.keypoints[c] - clean[c], axis=1) for c in ALL]).mean()
           for n, r in (("free", free), ("pulled", pulled))}
    # The data still decide what they see (the pull holds this frame's fit to the previous one,
    # itself fitted with 10 % of its keypoints missing: 5.2 against 4.6 mm here, 4.2 against
    # 4.4 mm on average over 12 such pairs).
    assert err["pulled"] < 6.5e-3, err
    # A pull far stiffer than any motion holds the start (the root's rotation too).
    stiff = fit_frame(frank, kp, FitOptions(warm_start=True, temporal_pose_sigma_rad=1e-5, temporal_expression_sigma=1e-5),
                      initial=cold.params)
    for name in ("body_pose", "left_hand_pose", "face_pose", "expression"):
        assert np.abs(stiff.block(frank, name) - cold.block(frank, name)).max() < 1e-3, name
    with pytest.raises(ValueError, match="temporal_pose_sigma_rad"):
        fit_frame(frank, kp, FitOptions(warm_start=True, temporal_pose_sigma_rad=-0.1), initial=cold.params)


def test_final_stage_solver_choice_gives_the_same_fit(frank, ctx):
    """The cold final stage's dense Schur solve takes the same steps as the sparse Cholesky
    (final_dense_schur=False): the same fit up to rounding."""
    from totalcapture.synthetic.frames import make_frame
    f = make_frame(frank, 3, ALL, missing=0.1, ctx=ctx)
    kp = {c: f.keypoints[c] for c in ALL}
    schur = fit_frame(frank, kp)
    sparse = fit_frame(frank, kp, FitOptions(final_dense_schur=False))
    assert schur.iterations == sparse.iterations
    assert np.abs(schur.vertices - sparse.vertices).max() < 1e-5


def test_options_are_the_cpp_structs_typed_and_documented():
    """FitOptions and IcpOptions are the C++ structs themselves (one owner of every name, default and
    doc): typed attributes with docs, a keyword constructor that refuses unknown names and wrong
    types naming the option, replace, to_dict, repr of what differs from the defaults, equality,
    copy and pickle."""
    import copy
    import pickle
    from totalcapture import FitOptions as Exported, IcpOptions
    assert Exported is FitOptions
    o = FitOptions(warm_start=True, body_sigma_m=0.02, loss="huber", icp=IcpOptions(searches=2))
    assert (o.warm_start, o.body_sigma_m, o.loss, o.icp.searches) == (True, 0.02, "huber", 2)
    assert repr(o) == "FitOptions(body_sigma_m=0.02, loss='huber', warm_start=True, icp=IcpOptions(searches=2))"
    assert repr(FitOptions()) == "FitOptions()"
    assert o.replace(warm_start=False).warm_start is False and o.warm_start is True
    d = o.to_dict()
    assert d["body_sigma_m"] == 0.02 and d["icp"]["searches"] == 2 and d["linear_solver"] == "sparse"
    assert FitOptions(**d) == o and FitOptions() != o
    assert pickle.loads(pickle.dumps(o)) == o and copy.deepcopy(o) == o
    o.icp.searches = 5                                   # the nested options are the object itself
    assert o.icp.searches == 5
    for name, group in FitOptions.option_groups().items():
        for field in group:
            doc = getattr(FitOptions, field).__doc__
            assert doc and len(doc) > 10, field
    assert "warm start:" in FitOptions.__doc__ and "temporal_pose_sigma_rad" in FitOptions.__doc__
    with pytest.raises(TypeError, match="unknown option 'warm_strat' \\(did you mean 'warm_start'\\?\\)"):
        FitOptions(warm_strat=True)
    with pytest.raises(TypeError, match="FitOptions.body_sigma_m: expected a number"):
        FitOptions(body_sigma_m="1 cm")
    with pytest.raises(TypeError, match="FitOptions.all_iterations: expected an integer"):
        FitOptions(all_iterations=2.5)
    with pytest.raises(TypeError, match="FitOptions.warm_start: expected True or False"):
        FitOptions(warm_start=1)
    with pytest.raises(ValueError, match="FitOptions.loss: expected none, huber or cauchy"):
        FitOptions(loss="l1")
    with pytest.raises(ValueError, match="IcpOptions.part_weights"):
        IcpOptions(part_weights=[1, 2])
    with pytest.raises(TypeError, match="FitOptions.icp: expected IcpOptions or a dict"):
        FitOptions(icp=3)
    assert FitOptions(all_iterations=np.int64(7)).all_iterations == 7


def test_start_pose_bends_the_elbows_about_their_hinges_and_gives_pronation_to_the_forearm(frank):
    """Two-bone IK in the closed-form start: arms with the upper arm turned and twisted, the elbow
    bent about its hinge and the forearm pronated, seen without noise, start at that pose (a
    shortest-arc aim had bent the elbow sideways and left the hand's turn at the wrist, past its
    +-20 degree twist range)."""
    from scipy.spatial.transform import Rotation
    from totalcapture.fitting import start_pose
    from totalcapture.model.keypoint_regressors import keypoint_regressors, regress
    frames = frank.limits["body_pose"][0]
    names = frank.parts["body"].joint_names
    bp = frank.block("body_pose")
    x = frank.zero_params()
    for side in ("l", "r"):
        u, f = names.index(f"upperarm_{side}"), names.index(f"lowerarm_{side}")
        x[bp][3 * u:3 * u + 3] = frames[u] @ np.array([0.7, 0.3, -0.4])
        # Pronation about the forearm's bone (limit axis 0), then flexion about the hinge (minus axis 2).
        forearm = Rotation.from_rotvec(-1.0 * frames[f][:, 2]) * Rotation.from_rotvec(0.9 * frames[f][:, 0])
        x[bp][3 * f:3 * f + 3] = forearm.as_rotvec()
    regs = keypoint_regressors(frank)
    v = frank.forward(x)
    kp = {c: np.concatenate([regress(regs[c], v), np.ones((len(regs[c][0]) - 1, 1))], axis=1)
          for c in ("body25", "hand21_left", "hand21_right")}
    start = start_pose(frank, kp)
    for side in ("l", "r"):
        for joint in ("upperarm", "lowerarm", "hand"):
            j = names.index(f"{joint}_{side}")
            got, want = (Rotation.from_rotvec(p[bp][3 * j:3 * j + 3]) for p in (start, x))
            assert np.degrees((got.inv() * want).magnitude()) < 3.0, (joint, side)
    posed = regress(regs["body25"], frank.forward(start))
    assert np.linalg.norm(posed - kp["body25"][:, :3], axis=1)[[3, 4, 6, 7]].max() < 0.005  # elbows, wrists
    assert start_pose(frank, {"body25": np.full((25, 4), np.nan)}) is None

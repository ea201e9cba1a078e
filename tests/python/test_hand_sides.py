"""Hands given on the wrong side (cpp/solver/hand_sides.h): swapped back, relabelled or left out,
with a warning; a body whose own wrist keypoints are swapped leaves the hands alone; the C++
binary does the same as the Python API."""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from totalcapture.fitting import FitOptions, fit_frame

ALL = ["body25", "hand21_left", "hand21_right", "face70"]
R_WRIST, L_WRIST = 4, 7     # BODY_25


@pytest.fixture(scope="module")
def frame(frank, ctx):
    from totalcapture.synthetic.frames import make_frame
    f = make_frame(frank, 2, ALL, missing=0.1, ctx=ctx)
    for c in ("body25", "hand21_left", "hand21_right"):   # this test needs both wrists of each
        assert np.isfinite(f.keypoints[c][[0] if c != "body25" else [R_WRIST, L_WRIST]]).all()
    return f


def _swapped(kp):
    out = dict(kp)
    out["hand21_left"], out["hand21_right"] = kp["hand21_right"], kp["hand21_left"]
    return out


def _wrist_errors(result, frame):
    e = np.linalg.norm(result.keypoints["body25"] - frame.clean["body25"], axis=1)
    return e[[R_WRIST, L_WRIST]]


def test_swapped_hands_are_swapped_back_and_fit_as_if_given_right(frank, frame):
    kp = {c: frame.keypoints[c] for c in ALL}
    right = fit_frame(frank, kp)
    fixed = fit_frame(frank, _swapped(kp))
    assert right.warnings == right.input_changes == []
    assert len(fixed.input_changes) == 1 and "hand21_left and hand21_right swapped" in fixed.input_changes[0]
    assert "m from the body's left wrist" in fixed.input_changes[0] and fixed.warnings == fixed.input_changes
    np.testing.assert_array_equal(fixed.params, right.params)
    assert _wrist_errors(fixed, frame).max() < 0.02
    # The keypoints stay under the names given, fitted to the hand they are: "hand21_left" holds
    # the right hand's data and the model's right hand.
    assert list(fixed.keypoints) == ALL
    np.testing.assert_array_equal(fixed.keypoints["hand21_left"], right.keypoints["hand21_right"])
    np.testing.assert_array_equal(fixed.residuals_m["hand21_left"], right.residuals_m["hand21_right"])
    # Without the check the hands drag the wrists across the body.
    as_given = fit_frame(frank, _swapped(kp), FitOptions(fix_hand_sides=False))
    assert as_given.input_changes == [] and _wrist_errors(as_given, frame).min() > 0.2


def test_a_lone_hand_on_the_other_side_is_fitted_as_that_hand(frank, frame):
    kp = {"body25": frame.keypoints["body25"], "face70": frame.keypoints["face70"],
          "hand21_left": frame.keypoints["hand21_right"]}
    r = fit_frame(frank, kp)
    assert len(r.input_changes) == 1 and r.input_changes[0].startswith("hand21_left fitted as hand21_right")
    assert list(r.keypoints) == ["body25", "face70", "hand21_left"]
    assert r.missing["hand21_left"] == int(np.isnan(frame.keypoints["hand21_right"][:, 0]).sum())
    e = np.linalg.norm(r.keypoints["hand21_left"] - frame.clean["hand21_right"], axis=1)
    assert np.nanmean(e) < 0.015 and _wrist_errors(r, frame).max() < 0.03


def test_a_second_copy_of_one_hand_is_left_out(frank, frame):
    kp = {c: frame.keypoints[c] for c in ALL}
    kp["hand21_right"] = frame.keypoints["hand21_left"]     # the left hand twice
    r = fit_frame(frank, kp)
    assert len(r.input_changes) == 1 and r.input_changes[0].startswith("hand21_right left out")
    assert "it repeats hand21_left" in r.input_changes[0]
    assert r.missing["hand21_right"] == 21 and np.isnan(r.residuals_m["hand21_right"]).all()
    assert _wrist_errors(r, frame)[1] < 0.02


def test_a_body_with_its_wrist_keypoints_swapped_leaves_the_hands_alone(frank, frame):
    kp = {c: frame.keypoints[c].copy() for c in ALL}
    kp["body25"][[R_WRIST, L_WRIST]] = kp["body25"][[L_WRIST, R_WRIST]]
    r = fit_frame(frank, kp)
    assert r.input_changes == []
    assert _wrist_errors(r, frame).max() < 0.03          # the hands outvote the two wrist points


def test_a_hand_whose_side_the_body_does_not_see_is_left_as_given(frank, frame):
    kp = {c: frame.keypoints[c].copy() for c in ALL}
    kp["body25"][[L_WRIST, L_WRIST - 1]] = np.nan          # the body's left wrist and elbow unseen
    kp["hand21_left"][:, :3] += kp["body25"][R_WRIST, :3] + [0.05, 0, 0] - kp["hand21_left"][0, :3]
    assert fit_frame(frank, kp).input_changes == []           # hands 5 cm apart, by the right wrist
    del kp["hand21_right"]
    assert fit_frame(frank, kp).input_changes == []


def test_a_hand_on_the_wrong_side_with_a_stray_one_is_not_swapped_with_it(frank, frame):
    kp = {c: frame.keypoints[c].copy() for c in ALL}
    kp["hand21_left"] = frame.keypoints["hand21_right"].copy()      # at the right wrist
    kp["hand21_right"][:, :3] += [0.0, 1.0, 0.0]                     # someone else's, 1 m away
    r = fit_frame(frank, kp)
    assert len(r.input_changes) == 1 and r.input_changes[0].startswith("hand21_left left as given")
    # With too few keypoints to judge, the other set is swapped away with it.
    kp["hand21_right"] = np.full((21, 4), np.nan)
    kp["hand21_right"][[5, 9]] = frame.keypoints["hand21_left"][[5, 9]]
    r = fit_frame(frank, kp)
    assert len(r.input_changes) == 1 and "swapped" in r.input_changes[0] and "too few keypoints" in r.input_changes[0]
    assert _wrist_errors(r, frame).max() < 0.03


def test_hands_held_together_are_left_as_given(frank, frame):
    kp = {c: frame.keypoints[c].copy() for c in ALL}
    mid = 0.5 * (kp["body25"][R_WRIST, :3] + kp["body25"][L_WRIST, :3])
    for c, w in (("hand21_left", L_WRIST), ("hand21_right", R_WRIST)):   # both hands moved to 6 cm apart
        shift = mid + 0.03 * np.sign(w - 5.5) * np.array([1.0, 0, 0]) - kp["body25"][w, :3]
        kp[c][:, :3] += shift
        kp["body25"][w, :3] += shift
    r = fit_frame(frank, _swapped(kp))
    assert r.input_changes == []


def test_cpp_binary_fixes_the_same_way(frank, frame, tmp_path):
    from totalcapture.io.frame_file import write_frame
    binary = shutil.which("fit_frame") or next(iter(Path(__file__).resolve().parents[2].glob("build/*/fit_frame")), None)
    if binary is None:
        pytest.skip("the C++ fit_frame binary is not built (cmake --build build)")
    kp = {"body25": frame.keypoints["body25"], "face70": frame.keypoints["face70"],
          "hand21_left": frame.keypoints["hand21_right"]}
    path = tmp_path / "frame.json"
    write_frame(path, kp, frame=2)
    py_out, cpp_out = tmp_path / "py.json", tmp_path / "cpp.json"
    subprocess.run([sys.executable, "-m", "totalcapture.cli", "fit", "--frame", str(path), "--out", str(py_out),
                    "--model", frank.metadata["path"]], check=True, capture_output=True)
    done = subprocess.run([str(binary), "--model", frank.metadata["path"], "--frame", str(path), "--out", str(cpp_out)],
                          check=True, capture_output=True, text=True)
    assert "warning: hand21_left fitted as hand21_right" in done.stderr
    a, b = json.loads(py_out.read_text()), json.loads(cpp_out.read_text())
    assert a["input_changes"] == b["input_changes"] and len(a["input_changes"]) == 1
    assert sorted(a["keypoints"]) == sorted(b["keypoints"]) == ["body25", "face70", "hand21_left"]
    for block in a["parameters"]:
        np.testing.assert_allclose(a["parameters"][block], b["parameters"][block], atol=1e-9)
    for c in a["keypoints"]:
        assert a["keypoints"][c]["missing"] == b["keypoints"][c]["missing"]


def test_a_capture_run_counts_the_frames_whose_hands_were_swapped(frank, ctx, tmp_path, capsys):
    from totalcapture.cli import main as cli_main
    from totalcapture.io.frame_file import write_frame
    from totalcapture.synthetic.frames import make_frame
    folder = tmp_path / "keypoints3d"
    folder.mkdir()
    for i, seed in enumerate((2, 5, 8)):
        f = make_frame(frank, seed, ALL, missing=0.0, ctx=ctx)
        kp = {c: f.keypoints[c] for c in ALL}
        write_frame(folder / f"{i:06d}_p0.json", _swapped(kp) if i == 1 else kp, frame=i)
    out = tmp_path / "out"
    assert cli_main(["fit", "--keypoints3d", str(folder), "--out", str(out), "--model", str(frank.metadata["path"]),
                     "--quiet", "--no-meshes"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["fits"] == 3 and s["fits_with_input_changes"] == 1
    assert s["input_changes"][0]["frame"] == 1 and "swapped" in s["input_changes"][0]["change"]
    frame = json.loads((out / "frames" / "000001.json").read_text())
    assert "swapped" in frame["people"][0]["input_changes"][0]
    assert "input_changes" not in json.loads((out / "frames" / "000000.json").read_text())["people"][0]
    assert "hands given on the wrong side: 1 fits changed" in capsys.readouterr().out

"""The bad-input corpus: every way of getting the input wrong that we know of (issue 23's cases
and more), each with its verdict. Each case is a call and what a user must see: an error whose
message matches (naming the argument, option, file or field), or a result flagged with a warning
that matches. None may crash, and none may pass silently. docs/reliability.md lists the same
cases with the messages (regenerate its table: python tests/python/test_bad_input_corpus.py).

Real-capture cases use ../shared/data/real (CI has it; a fresh clone without it skips them).
"""
from __future__ import annotations

import json
import os
import re
import shutil
import struct
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

import numpy as np
import pytest

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real"
P2S = REAL / "pose2sim_balancing"
CAL = REAL / "caliscope_4cam"


@dataclass
class Case:
    name: str                      # id
    group: str                     # core, keypoints, start, results, files, outputs, cameras
    what: str                      # the bad input, in a user's words
    run: Callable                  # (env) -> result, or raises
    error: Optional[str] = None    # regex the error must match (the verdict is an error)
    warning: Optional[str] = None  # regex one warning of the result must match (the verdict is a flag)
    handled: Optional[str] = None  # regex the returned account must match (the input is dealt with, e.g. removed)
    real: bool = False             # needs ../shared/data/real


class Env:
    """What the cases draw on: the model (Python and core), a good synthetic frame, a temp folder."""

    def __init__(self, frank, tmp: Path) -> None:
        from totalcapture.fitting.frame_fit import _core_of
        from totalcapture.synthetic.frames import make_frame
        self.frank, self.tmp = frank, tmp
        self.core = _core_of(frank)
        f = make_frame(frank, 11, ["body25", "body25b", "hand21_left", "hand21_right", "face70"], missing=0.05,
                       sigma_m={"body": 0.005, "hands": 0.002, "face": 0.001})
        self.frame = f.keypoints
        self.params = f.params
        self._n = 0

    def body(self) -> dict:
        return {"body25": self.frame["body25"].copy()}

    def all(self) -> dict:
        return {c: self.frame[c].copy() for c in ("body25", "hand21_left", "hand21_right", "face70")}

    def path(self, name: str) -> Path:
        self._n += 1
        p = self.tmp / f"{self._n:03d}_{name}"
        p.parent.mkdir(parents=True, exist_ok=True)
        return p

    def sets(self, names=("body25",)) -> list:
        from totalcapture.fitting.frame_fit import _core_sets
        from totalcapture.fitting.input_check import check_keypoints
        return _core_sets(self.frank, check_keypoints(self.frank, {n: self.frame[n] for n in names}))


# ---- helpers the cases use ----------------------------------------------------------------------
def fit(env: Env, keypoints: dict, **kw):
    from totalcapture.fitting import FitOptions, fit_frame
    options = kw.pop("options", FitOptions(all_iterations=5, body_iterations=5))
    return fit_frame(env.frank, keypoints, options, **kw)


def scaled(env: Env, factor: float, names=("body25",)) -> dict:
    return {n: env.frame[n] * [factor, factor, factor, 1] for n in names}


def with_set(env: Env, **change) -> list:
    sets = env.sets()
    sets[0].update(change)
    return sets


def longer_set(env: Env, name: str, rows: int) -> list:
    s = env.sets((name,))[0]
    extra = rows - (len(s["indptr"]) - 1)
    s["indptr"] = np.concatenate([s["indptr"], s["indptr"][-1] + np.arange(1, extra + 1)]).astype(np.int32)
    s["ids"] = np.concatenate([s["ids"], np.zeros(extra, np.int32)])
    s["weights"] = np.concatenate([s["weights"], np.ones(extra)])
    s["targets"] = np.zeros((rows, 3))
    s["confidences"] = np.ones(rows)
    return env.sets(("body25",)) + [s] if name != "body25" else [s]


def model_bytes(env: Env, edit: Callable[[dict], None]) -> Path:
    """A small part model file (written like ours), its manifest edited."""
    from conftest import make_random_model
    p = env.path("part.tcm")
    make_random_model(3).save(p)
    data = p.read_bytes()
    mlen, blen = struct.unpack_from("<QQ", data, 8)
    text = edit_manifest(data[24:24 + mlen], edit)
    p.write_bytes(b"TCMODEL\0" + struct.pack("<QQ", len(text), blen) + text + data[24 + mlen:])
    return p


def edit_manifest(raw: bytes, edit) -> bytes:
    text = edit(raw.rstrip(b" ")) if callable(edit) else raw
    return text + b" " * (-len(text) % 8)


def frame_file(env: Env, text: str) -> Path:
    p = env.path("frame.json")
    p.write_text(text, encoding="utf-8")
    return p


def good_frame_text(env: Env) -> str:
    from totalcapture.io.frame_file import write_frame
    p = env.path("good_frame.json")
    write_frame(p, env.body())
    return p.read_text()


def cli(*args: str, cwd: Optional[Path] = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "totalcapture.cli", *args], capture_output=True, text=True, cwd=cwd)


def cli_error(*args: str) -> str:
    """The CLI's error (it must exit 1 with one)."""
    r = cli(*args)
    assert r.returncode == 1, f"exit {r.returncode}: {r.stdout[-500:]} {r.stderr[-500:]}"
    raise ValueError(r.stderr.strip().splitlines()[-1])


def trc_text(rows_cut: int = 0, units: str = "m", scale: float = 1.0) -> str:
    """Pose2Sim's TRC of the real capture, its coordinates scaled, `rows_cut` rows cut short."""
    src = next((P2S / "pose-3d").glob("*.trc")).read_text().splitlines()
    out = []
    for k, line in enumerate(src):
        if k == 2:
            f = line.split("\t")
            f[4] = units
            line = "\t".join(f)
        if k >= 5 and scale != 1.0:
            f = line.split("\t")
            line = "\t".join(f[:2] + [f"{float(v) * scale:.6f}" if v else "" for v in f[2:]])
        if 5 <= k < 5 + rows_cut:
            line = "\t".join(line.split("\t")[:30])
        out.append(line)
    return "\n".join(out) + "\n"


def trc_run(env: Env, text: str):
    from totalcapture.pipeline.capture_input import people_from_keypoints3d
    from totalcapture.pipeline.input_plausibility import check_capture_keypoints
    p = env.path("trial.trc")
    p.write_text(text)
    people = people_from_keypoints3d(p)
    check_capture_keypoints(env.frank, people)
    return people


def openpose_copy(env: Env, change: Callable[[Path], None]) -> Path:
    dst = env.path("pose")
    shutil.copytree(P2S / "pose", dst)
    change(dst)
    return dst


def read_p2s(env: Env, pose: Path, layout: str = "body25b", videos: Optional[Path] = None):
    """read_capture on the real Pose2Sim capture with its detections changed; returns a result whose
    warnings are the camera report's problems."""
    from totalcapture.pipeline.run_capture import read_capture
    c = read_capture(calibration=str(P2S / "Calib_qualisys.toml"), detections=str(pose), layout=layout,
                     videos=None if videos is None else str(videos), progress=False)
    return Flagged(c.camera_report.problems)


def shift_frames(folder: Path, shift: int) -> None:
    files = sorted(folder.glob("*.json"))
    moved = [(f, folder / f"tmp_{int(re.findall(r'[0-9]+', f.stem)[-1]) + shift:04d}.json") for f in files]
    for a, b in moved:
        a.rename(b)
    for _, b in moved:
        b.rename(folder / b.name.replace("tmp_", folder.name.split("_")[0] + "."))


class Handled(str):
    """What was done about an input that needs no message (a killed run's leftovers removed)."""


class Flagged:
    """A result that is only its warnings (camera reports, reader remarks)."""

    def __init__(self, warnings) -> None:
        self.warnings = list(warnings)


def locked_folder(env: Env) -> Path:
    """An output folder another process holds the run lock of (a child that sleeps)."""
    out = env.path("locked_out")
    out.mkdir()
    code = ("import sys, time; sys.path[:0] = [p for p in sys.argv[2:] if p]\n"
            "from totalcapture.io.run_lock import run_lock\n"
            "with run_lock(sys.argv[1]):\n    print('locked', flush=True); time.sleep(30)\n")
    env.holder = subprocess.Popen([sys.executable, "-c", code, str(out), *sys.path], stdout=subprocess.PIPE, text=True)
    assert env.holder.stdout.readline().strip() == "locked"
    return out


def second_run_into_locked(env: Env):
    from totalcapture.pipeline.fit_capture import fit_capture
    from totalcapture.pipeline.people_frames import PeopleFrames, PersonFrame
    out = locked_folder(env)
    try:
        fit_capture(env.frank, PeopleFrames({0: [PersonFrame(0, env.body())]}), out)
    finally:
        env.holder.kill()
        env.holder.wait()


def resume_removes_temporaries(env: Env):
    from totalcapture.pipeline.fit_capture import CaptureFitOptions, fit_capture
    from totalcapture.pipeline.people_frames import PeopleFrames, PersonFrame
    out = env.path("killed_run")
    (out / "meshes").mkdir(parents=True)
    left = out / "meshes" / "000000_p0.ply.a1b2c3d4.tmp.ply"
    left.write_bytes(b"")                             # what a SIGKILL during a mesh write leaves
    fit_capture(env.frank, PeopleFrames({0: [PersonFrame(0, env.body())]}), out,
                CaptureFitOptions(progress=False))
    leftovers = [p.name for p in out.rglob("*") if ".tmp" in p.name or p.name == ".totalcapture.lock"]
    return Handled(f"left behind: {leftovers}" if leftovers else
                   "removed when the run starts again: no temporary file or lock left after it")


def hand_reversed(env: Env) -> dict:
    kp = env.all()
    kp["hand21_left"] = kp["hand21_left"][::-1].copy()
    return kp


def one_point_far(env: Env) -> dict:
    kp = env.body()
    kp["body25"][4, :3] += [1000.0, 0, 0]
    return kp


def identity_of_warm(env: Env, value) -> np.ndarray:
    x = env.params.copy()
    x[env.frank.block("body_identity")] = value
    return x


def warm(env: Env, initial):
    from totalcapture.fitting import FitOptions
    return fit(env, env.body(), initial=initial, options=FitOptions(warm_start=True, all_iterations=5))


# ---- the corpus ---------------------------------------------------------------------------------
def _o(**kw):
    from totalcapture import FitOptions
    return FitOptions(**kw)


def _i(**kw):
    from totalcapture import IcpOptions
    return IcpOptions(**kw)


CASES: list[Case] = [
    # The extension called with what Python can pass it: named errors, never a crash.
    Case("source_offset_6", "core", "FrankModel.source_offset(6)", lambda e: e.core.source_offset(6),
         error=r"part: expected 0\.\.3 .* got 6"),
    Case("source_offset_max_int", "core", "FrankModel.source_offset(2**31 - 1)",
         lambda e: e.core.source_offset(2 ** 31 - 1), error=r"part: expected 0\.\.3"),
    Case("source_offset_float", "core", "FrankModel.source_offset(1.5)", lambda e: e.core.source_offset(1.5),
         error=r"part: expected an integer, got float"),
    Case("hand_22_rows", "core", "closed_form_start with 22 rows named hand21_left",
         lambda e: e.core.closed_form_start(longer_set(e, "hand21_left", 22)),
         error=r"keypoints\[hand21_left\]: the model's hand21_left has 21 keypoints, got 22"),
    Case("body_26_rows", "core", "fit with 26 rows named body25",
         lambda e: e.core.fit(longer_set(e, "body25", 26), e.frank.zero_params()),
         error=r"keypoints\[body25\]: the model's body25 has 25 keypoints, got 26"),
    Case("body_200_rows", "core", "closed_form_start with 200 rows named body25",
         lambda e: e.core.closed_form_start(longer_set(e, "body25", 200)), error=r"has 25 keypoints, got 200"),
    Case("set_missing_name", "core", "a keypoint set without 'name'",
         lambda e: e.core.fit([{k: v for k, v in e.sets()[0].items() if k != "name"}], e.frank.zero_params()),
         error=r"keypoint_sets\[0\]: missing key 'name'"),
    Case("set_unknown_key", "core", "a keypoint set with a misspelt key ('confidence')",
         lambda e: e.core.fit(with_set(e, confidence=1.0), e.frank.zero_params()),
         error=r"keypoint_sets\[0\]: unknown key 'confidence'"),
    Case("sets_not_a_list", "core", "keypoint_sets given as a dict",
         lambda e: e.core.closed_form_start({"body25": 1}), error=r"keypoint_sets: expected a list, got dict"),
    Case("set_group_unknown", "core", "a set of group 'feet'",
         lambda e: e.core.fit(with_set(e, group="feet"), e.frank.zero_params()),
         error=r"keypoint_sets\[0\]\.group: expected body, hands or face"),
    Case("set_group_mismatch", "core", "body25 given as group 'hands'",
         lambda e: e.core.fit(with_set(e, group="hands"), e.frank.zero_params()),
         error=r"body25 is a body convention, got \"hands\""),
    Case("set_torso_range", "core", "a torso index beyond the set",
         lambda e: e.core.fit(with_set(e, torso=[0, 99]), e.frank.zero_params()),
         error=r"keypoints\[body25\]\.torso: index 99 .* outside \[0, 25\)"),
    Case("set_targets_inf", "core", "an infinite target",
         lambda e: e.core.fit(with_set(e, targets=np.where(np.arange(75).reshape(25, 3) == 4, np.inf,
                                                             e.sets()[0]["targets"])), e.frank.zero_params()),
         error=r"keypoints\[body25\]\.targets: inf .* not finite"),
    Case("set_targets_huge", "core", "a target 1e300 m away",
         lambda e: e.core.fit(with_set(e, targets=e.sets()[0]["targets"] + 1e300), e.frank.zero_params()),
         error=r"keypoints\[body25\]\.targets: .* beyond \+-1e\+06"),
    Case("set_confidence_core", "core", "a confidence of 2 given to the core",
         lambda e: e.core.fit(with_set(e, confidences=np.full(25, 2.0)), e.frank.zero_params()),
         error=r"keypoints\[body25\]\.confidences: expected values in \[0, 1\] or NaN, got 2"),
    Case("set_twice", "core", "the same convention twice",
         lambda e: e.core.fit(e.sets() + e.sets(), e.frank.zero_params()), error=r"\"body25\" is given twice"),
    Case("options_dict", "core", "options given as a dict",
         lambda e: e.core.fit(e.sets(), e.frank.zero_params(), {"all_iterations": 2}),
         error=r"options: expected FitOptions, got dict"),
    Case("track_model_none", "core", "track_frame with model=None",
         lambda e: __import__("totalcapture._core", fromlist=["_core"]).track_frame(None, e.sets(), e.frank.zero_params()),
         error=r"(?s)incompatible function arguments.*model: totalcapture\._core\.FrankModel"),
    Case("refine_model_none", "core", "refine_window with model=None and no frames",
         lambda e: __import__("totalcapture._core", fromlist=["_core"]).refine_window(None, [], e.frank.zero_params(),
                                                                                      1 / 30),
         error=r"(?s)incompatible function arguments.*model: totalcapture\._core\.FrankModel"),
    Case("visibility_options_type", "core", "visible_vertices given FitOptions as its options",
         lambda e: __import__("totalcapture._core", fromlist=["_core"]).visible_vertices(
             np.zeros((3, 3)), np.array([[0, 1, 2]], np.int32), options=__import__("totalcapture").FitOptions(),
             camera={"R": np.eye(3), "t": np.array([0.0, 0.0, 2.0]), "fx": 500.0, "fy": 500.0, "cx": 160.0,
                     "cy": 120.0, "width": 320, "height": 240}),
         error=r"options: expected VisibilityOptions, got FitOptions"),
    Case("initial_bool", "core", "initial parameters as booleans",
         lambda e: e.core.fit(e.sets(), np.zeros(e.frank.num_params, bool)),
         error=r"initial: expected a real numeric array .* bool"),
    Case("forward_negative_id", "core", "FrankModel.forward with point id -1",
         lambda e: e.core.forward(e.frank.zero_params(), [-1]), error=r"point_ids: index -1 .* outside"),
    Case("forward_nan", "core", "FrankModel.forward with a NaN parameter",
         lambda e: e.core.forward(np.full(e.frank.num_params, np.nan)), error=r"params: contains a non-finite value"),
    Case("load_path_int", "core", "FrankModel.load(123)", lambda e: e.core.load(123),
         error=r"path: expected a file path \(str or os.PathLike\), got int"),
    Case("load_path_nul", "core", "a path with a NUL character",
         lambda e: __import__("totalcapture._core", fromlist=["_core"]).load_model_file("a\0b"),
         error=r"path: the path contains a NUL character"),
    Case("manifest_not_utf8", "core", "a model manifest with a byte that is not UTF-8 (C++ reader)",
         lambda e: __import__("totalcapture._core", fromlist=["_core"]).load_model_file(
             model_bytes(e, lambda t: t.replace(b'"random"', b'"rand\xffom"', 1))),
         error=r"manifest: not UTF-8 text \(byte 0xff at \d+\)"),
    Case("manifest_not_utf8_py", "core", "the same, read by the Python reader",
         lambda e: __import__("totalcapture").read_model_file(
             model_bytes(e, lambda t: t.replace(b'"random"', b'"rand\xffom"', 1))),
         error=r"manifest: not UTF-8 text \(byte 0xff"),
    Case("manifest_duplicate_key", "core", "a model manifest naming \"format\" twice",
         lambda e: __import__("totalcapture._core", fromlist=["_core"]).load_model_file(
             model_bytes(e, lambda t: t[:-1] + b', "format": "x"}')),
         error=r"manifest: key \"format\" appears twice"),
    Case("manifest_duplicate_key_py", "core", "the same, read by the Python reader",
         lambda e: __import__("totalcapture").read_model_file(model_bytes(e, lambda t: t[:-1] + b', "format": "x"}')),
         error=r"manifest: key 'format' appears twice"),
    # Options: the public name and the range.
    Case("option_type", "options", "FitOptions(body_sigma_m='x')", lambda e: _o(body_sigma_m="x"),
         error=r"FitOptions\.body_sigma_m: expected a number, got 'x'"),
    Case("option_sigma_negative", "options", "FitOptions(body_sigma_m=-0.01)", lambda e: _o(body_sigma_m=-0.01),
         error=r"FitOptions\.body_sigma_m: expected a finite number > 0, got -0\.01"),
    Case("option_hand_sigma_zero", "options", "FitOptions(hand_sigma_m=0)", lambda e: _o(hand_sigma_m=0.0),
         error=r"FitOptions\.hand_sigma_m: expected a finite number > 0, got 0"),
    Case("option_loss_scale", "options", "FitOptions(loss_scale_sigmas=nan)",
         lambda e: _o(loss_scale_sigmas=float("nan")), error=r"FitOptions\.loss_scale_sigmas: expected a finite number > 0"),
    Case("option_threads", "options", "FitOptions(num_threads=0)", lambda e: _o(num_threads=0),
         error=r"FitOptions\.num_threads: expected an integer in \[1, 256\], got 0"),
    Case("option_iterations", "options", "FitOptions(all_iterations=10**9)", lambda e: _o(all_iterations=10 ** 9),
         error=r"FitOptions\.all_iterations: expected an integer in \[0, 100000\]"),
    Case("option_unknown", "options", "FitOptions(warm_strat=True)", lambda e: _o(warm_strat=True),
         error=r"unknown option 'warm_strat' \(did you mean 'warm_start'\?\)"),
    Case("option_text_not_unicode", "options", "FitOptions(loss='\\udcff')", lambda e: _o(loss="\udcff"),
         error=r"FitOptions\.loss: text that is not valid Unicode"),
    Case("option_limits_block", "options", "FitOptions(limits=[('nope', ...)]) in a fit",
         lambda e: fit(e, e.body(), options=_o(limits=[("nope", np.tile(np.eye(3), (2, 1, 1)), -np.ones((2, 3)),
                                                              np.ones((2, 3)))])),
         error=r"FitOptions\.limits\[nope\]: not a pose block of the model"),
    Case("icp_neighbours", "options", "IcpOptions(normal_neighbours=10**7) (ran 49 s)",
         lambda e: _i(normal_neighbours=10 ** 7), error=r"IcpOptions\.normal_neighbours: expected an integer in \[3, 100\]"),
    Case("icp_distances", "options", "IcpOptions(end_distance_m=0.5) beyond start_distance_m",
         lambda e: _i(end_distance_m=0.5), error=r"IcpOptions\.end_distance_m: expected at most start_distance_m"),
    Case("icp_nested_dict", "options", "FitOptions(icp={'searches': 0})", lambda e: _o(icp={"searches": 0}),
         error=r"IcpOptions\.searches: expected an integer in \[1, 100\], got 0"),
    # Keypoints given to fit_frame, from the API or any file: units, numbers, layout.
    Case("decimetres", "keypoints", "keypoints in decimetres (residual 5 m before)", lambda e: fit(e, scaled(e, 10)),
         error=r"keypoints\[body25\]: bones are 9\.\d+ x the model's .* decimetres: divide by 10"),
    Case("feet", "keypoints", "keypoints in feet (69 mm residual before)", lambda e: fit(e, scaled(e, 1 / 0.3048)),
         error=r"keypoints\[body25\]: bones are 3\.\d+ x .* feet: divide by 3\.281"),
    Case("inches", "keypoints", "keypoints in inches", lambda e: fit(e, scaled(e, 1 / 0.0254)), error=r"inches: divide by 39\.37"),
    Case("centimetres", "keypoints", "keypoints in centimetres", lambda e: fit(e, scaled(e, 100)),
         error=r"centimetres: divide by 100"),
    Case("millimetres", "keypoints", "keypoints in millimetres", lambda e: fit(e, scaled(e, 1000)),
         error=r"millimetres: divide by 1000"),
    Case("divided_by_100", "keypoints", "metres divided by 100 once too often", lambda e: fit(e, scaled(e, 0.01)),
         error=r"multiply by 100"),
    Case("hands_in_feet", "keypoints", "only hands, in feet",
         lambda e: fit(e, scaled(e, 1 / 0.3048, ("hand21_left",))), error=r"keypoints\[hand21_left\]: .*feet"),
    Case("face_in_mm", "keypoints", "a face in millimetres (no bones: its spread)",
         lambda e: fit(e, {"body25": e.frame["body25"], **scaled(e, 1000, ("face70",))}),
         error=r"keypoints\[face70\]: spread over .* millimetres"),
    Case("booleans", "keypoints", "a boolean array as coordinates",
         lambda e: fit(e, {"body25": np.ones((25, 4), bool)}), error=r"keypoints\[body25\]: expected numbers .* dtype bool"),
    Case("strings", "keypoints", "strings as coordinates",
         lambda e: fit(e, {"body25": e.frame["body25"].astype(str)}), error=r"keypoints\[body25\]: expected numbers .* dtype <U"),
    Case("object_bools", "keypoints", "a list holding True among the numbers",
         lambda e: fit(e, {"body25": [[True, 0, 1, 1]] + e.frame["body25"][1:].tolist()}),
         error=r"keypoints\[body25\]: expected numbers, got bool"),
    Case("confidence_huge", "keypoints", "one point at confidence 1e6 (dragged the body 256 mm)",
         lambda e: fit(e, {"body25": np.where(np.arange(100).reshape(25, 4) == 3, 1e6, e.frame["body25"])}),
         error=r"keypoints\[body25\]: confidences must be in \[0, 1\] .* got 1e\+06 at point 0"),
    Case("wrong_shape", "keypoints", "24 body25 rows", lambda e: fit(e, {"body25": e.frame["body25"][:24]}),
         error=r"keypoints\[body25\]: expected shape \(25, 4\)"),
    Case("unknown_convention", "keypoints", "a convention the model does not have",
         lambda e: fit(e, {"body99": e.frame["body25"]}), error=r"unknown convention 'body99'; known: body25"),
    Case("keypoints_list", "keypoints", "keypoints as a list, not a dict", lambda e: fit(e, [e.frame["body25"]]),
         error=r"keypoints: expected a dict of convention -> \(N, 4\) array, got list"),
    Case("keypoints_empty", "keypoints", "no convention", lambda e: fit(e, {}), error=r"keypoints: no convention given"),
    Case("same_points_twice", "keypoints", "one array given as body25 and as body25b",
         lambda e: fit(e, {"body25": e.frame["body25"], "body25b": e.frame["body25"]}),
         error=r"keypoints\[body25\] and keypoints\[body25b\]: 2\d of their points are the same"),
    Case("body25_as_body25b", "keypoints", "BODY_25 data given as body25b (413 mm residual before)",
         lambda e: fit(e, {"body25b": e.frame["body25"]}), warning=r"keypoints\[body25b\]: these look like body25 points"),
    Case("body25b_as_body25", "keypoints", "BODY_25B data given as body25",
         lambda e: fit(e, {"body25": e.frame["body25b"]}), warning=r"keypoints\[body25\]: these look like body25b points"),
    Case("hand_reversed", "keypoints", "a hand's points in reverse order", lambda e: fit(e, hand_reversed(e)),
         warning=r"keypoints\[hand21_left\]: these look like hand21_left's points in reverse order"),
    Case("stray_point", "keypoints", "one point 1 km away (was refused as 'centimetres or millimetres')",
         lambda e: fit(e, one_point_far(e)), warning=r"keypoints\[body25\]: point 4 far from the others .* left out"),
    Case("cloud_n6", "keypoints", "an (N, 6) cloud array (was reshaped into 2N points)",
         lambda e: fit(e, e.body(), cloud=np.zeros((100, 6))), error=r"cloud: expected an \(N, 3\) array"),
    Case("cloud_key", "core", "a cloud dict with a misspelt key",
         lambda e: e.core.fit(e.sets(), e.frank.zero_params(), None, {"point": np.zeros((5, 3))}),
         error=r"cloud: unknown key 'point'"),
    # Starts: a warm start from garbage is a cold start with a warning, a cold start's NaN an error.
    Case("warm_1e6", "start", "a warm start from parameters of 1e6", lambda e: warm(e, np.full(e.frank.num_params, 1e6)),
         warning=r"initial: .* a cold start was fitted instead of the warm start"),
    Case("warm_minus_1e308", "start", "a warm start from -1e308",
         lambda e: warm(e, np.full(e.frank.num_params, -1e308)), warning=r"initial: .*cold start was fitted"),
    Case("warm_pose_1e3", "start", "a warm start with a body pose of 1e3 rad",
         lambda e: warm(e, np.where(np.isin(np.arange(e.frank.num_params), np.arange(3, 69)), 1e3, e.params)),
         warning=r"initial: body_pose joint 0 is turned by .* rad; a cold start"),
    Case("warm_nan", "start", "a warm start from NaN", lambda e: warm(e, np.full(e.frank.num_params, np.nan)),
         warning=r"initial: translation\[0\] is nan; a cold start"),
    Case("warm_identity_far", "start", "a warm start with an identity of 50 standard deviations",
         lambda e: warm(e, identity_of_warm(e, 50.0)), warning=r"body_identity\[0\] = 50 lies beyond 10 standard"),
    Case("warm_far_away", "start", "a warm start 100 m from the keypoints",
         lambda e: warm(e, np.where(np.arange(e.frank.num_params) < 3, 100.0, e.params)),
         warning=r"the body's root lies .* m from the keypoints"),
    Case("cold_nan", "start", "a cold start's initial parameters with NaN",
         lambda e: fit(e, e.body(), initial=np.full(e.frank.num_params, np.nan)),
         error=r"initial: contains a non-finite value"),
    Case("initial_short", "start", "initial parameters of the wrong size",
         lambda e: fit(e, e.body(), initial=np.zeros(5)), error=r"initial: expected shape \(410,\)"),
    # Files.
    Case("frame_duplicate_key", "files", "a frame file naming body25 twice (the last won)",
         lambda e: __import__("totalcapture.io.frame_file", fromlist=["x"]).read_frame(
             frame_file(e, good_frame_text(e).replace('"keypoints": {', '"keypoints": {"body25": [], ', 1))),
         error=r"frame\.json: key 'body25' appears twice in one object"),
    Case("frame_not_json", "files", "a frame file that is not JSON",
         lambda e: __import__("totalcapture.io.frame_file", fromlist=["x"]).read_frame(frame_file(e, "{units: metre")),
         error=r"frame\.json: not valid JSON"),
    Case("frame_not_utf8", "files", "a frame file with a byte that is not UTF-8",
         lambda e: __import__("totalcapture.io.frame_file", fromlist=["x"]).read_frame(
             (lambda p: (p.write_bytes(b'{"x": "\xff"}'), p)[1])(e.path("frame.json"))),
         error=r"frame\.json: not UTF-8 text"),
    Case("frame_units", "files", "a frame file in 'inch'",
         lambda e: __import__("totalcapture.io.frame_file", fromlist=["x"]).read_frame(
             frame_file(e, good_frame_text(e).replace('"metre"', '"inch"'))), error=r"frame\.json: .*units"),
    Case("openpose_duplicate_key", "files", "an OpenPose file naming pose_keypoints_2d twice",
         lambda e: __import__("totalcapture.io.detections_openpose", fromlist=["x"]).read_openpose_json(
             frame_file(e, '{"version": 1.3, "people": [{"pose_keypoints_2d": [], "pose_keypoints_2d": []}]}')),
         error=r"key 'pose_keypoints_2d' appears twice"),
    Case("calibration_duplicate_key", "files", "a calibration JSON naming a camera's K twice",
         lambda e: __import__("totalcapture.io.calibration", fromlist=["x"]).read_calibration(
             frame_file(e, '{"cameras": [{"name": "a", "K": 1, "K": 2}]}')), error=r"key 'K' appears twice"),
    Case("trc_short_rows", "files", "TRC rows shorter than the header (read as missing markers without a word)",
         lambda e: Flagged(trc_run(e, trc_text(rows_cut=3)).warnings), real=True,
         warning=r"3 frame lines shorter than the header's 65 fields \(first: line 6, 30 fields\): their markers from "),
    Case("trc_mm_as_m", "files", "a TRC in millimetres whose header says m",
         lambda e: trc_run(e, trc_text(scale=1000.0)), real=True,
         error=r"trial\.trc: \d+ of \d+ frames sampled say: keypoints\[body25b\]: bones are .* millimetres"),
    # Outputs: checked before the work starts.
    Case("cli_mesh_suffix", "outputs", "fit --frame F --mesh x.xyzzy (wrote the result, then exit 1)",
         lambda e: cli_error("fit", "--frame", str(frame_file(e, good_frame_text(e))), "--out", str(e.path("r.json")),
                             "--mesh", str(e.path("x.xyzzy")), "--model", str(e.frank.metadata["path"])),
         error=r"--mesh .*x\.xyzzy: expected a file name ending in \.obj, \.ply, \.glb"),
    Case("cli_mesh_read_only", "outputs", "fit --frame F --mesh in a folder no one can write in (/proc/self)",
         lambda e: cli_error("fit", "--frame", str(frame_file(e, good_frame_text(e))), "--out", str(e.path("r.json")),
                             "--mesh", "/proc/self/m.ply", "--model", str(e.frank.metadata["path"])),
         error=r"--mesh /proc/self/m\.ply: cannot write in /proc/self \("),
    Case("cli_out_under_file", "outputs", "--out a_file/r.json ([Errno 17] File exists before)",
         lambda e: cli_error("fit", "--frame", str(frame_file(e, good_frame_text(e))),
                             "--out", str((lambda p: (p.write_text("x"), p)[1])(e.path("a_file")) / "r.json"),
                             "--model", str(e.frank.metadata["path"])),
         error=r"--out .*a_file/r\.json: .*a_file is a file, not a folder"),
    Case("cli_threads", "outputs", "fit --threads 0 (the option named by its flag)",
         lambda e: cli_error("fit", "--frame", str(frame_file(e, good_frame_text(e))), "--threads", "0",
                             "--model", str(e.frank.metadata["path"])),
         error=r"--threads: expected an integer in \[1, 256\], got 0"),
    Case("capture_out_is_file", "outputs", "a capture's output folder that is a file",
         lambda e: __import__("totalcapture.pipeline.fit_capture", fromlist=["x"]).fit_capture(
             e.frank, None, (lambda p: (p.write_text("x"), p)[1])(e.path("out_file"))),
         error=r"out_file: exists and is not a folder"),
    Case("two_runs_one_out", "outputs", "a second run into an --out another run is writing",
         second_run_into_locked, error=r"another run is writing into this folder \(process \d+"),
    Case("killed_run_temporaries", "outputs", "an empty *.tmp.ply a SIGKILL left in meshes/",
         resume_removes_temporaries, handled=r"^removed when the run starts again: no temporary file or lock left"),
    # Cameras of a capture (real Pose2Sim detections, changed).
    Case("camera_folder_missing", "cameras", "a camera's detection folder missing ('cameras left out: none')",
         lambda e: read_p2s(e, openpose_copy(e, lambda d: shutil.rmtree(d / "cam03_json"))), real=True,
         warning=r"camera cam_03: no detections in .*; fitted without it"),
    Case("camera_folder_empty", "cameras", "a camera's detection folder empty",
         lambda e: read_p2s(e, openpose_copy(e, lambda d: [f.unlink() for f in (d / "cam03_json").glob("*")])),
         real=True, warning=r"camera cam_03: no detections in"),
    Case("camera_half_frames", "cameras", "a camera missing half its frames",
         lambda e: read_p2s(e, openpose_copy(e, lambda d: [f.unlink() for f in sorted((d / "cam02_json").glob("*"))[50:]])),
         real=True, warning=r"camera cam_02: no detection file for 50 of 100 frames \(50-99\)"),
    Case("camera_out_of_sync", "cameras", "a camera's detections 6 frames late",
         lambda e: read_p2s(e, openpose_copy(e, lambda d: shift_frames(d / "cam04_json", 6))), real=True,
         warning=r"camera cam_04: its detections look [4-8] frames later than the other cameras'"),
    Case("video_missing", "cameras", "a camera's video missing (its overlays skipped silently)",
         lambda e: read_p2s(e, P2S / "pose", videos=(lambda d: (d.mkdir(), [(d / v.name).symlink_to(v) for v in
                                                                          sorted((P2S / "videos").glob("cam0[123].mp4"))],
                                                                d)[2])(e.path("videos"))),
         real=True, warning=r"camera cam_04: no video in .*videos; its overlays are not drawn"),
    Case("layout_body25_on_body25b", "cameras", "--layout body25 on BODY_25B detections (38.5 px, exit 0)",
         lambda e: __import__("totalcapture.pipeline.run_capture", fromlist=["x"]).run_capture(
             e.frank, e.path("out_layout"), calibration=str(P2S / "Calib_qualisys.toml"), detections=str(P2S / "pose"),
             layout="body25", frames="0:3"), real=True,
         error=r"pose: \d+ of \d+ frames sampled say: keypoints\[body25\]: these look like body25b points"),
]


@pytest.fixture(scope="module")
def env(frank, tmp_path_factory):
    return Env(frank, tmp_path_factory.mktemp("corpus"))


def outcome(env: Env, case: Case) -> tuple[str, str]:
    """('error', message), ('handled', account) or ('warnings', all of them joined)."""
    try:
        result = case.run(env)
    except (ValueError, TypeError, OSError, RuntimeError) as e:
        return "error", str(e)
    if isinstance(result, Handled):
        return "handled", str(result)
    return "warnings", " | ".join(getattr(result, "warnings", []) or [])


def test_the_corpus_is_large_and_every_verdict_is_stated():
    assert len(CASES) >= 60
    assert len({c.name for c in CASES}) == len(CASES)
    for c in CASES:
        assert sum(v is not None for v in (c.error, c.warning, c.handled)) == 1, c.name


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_bad_input_gets_its_verdict(env, case):
    if case.real and not REAL.is_dir():
        pytest.skip(f"needs the real captures in {REAL}")
    kind, text = outcome(env, case)
    expected, pattern = next((k, v) for k, v in (("error", case.error), ("warnings", case.warning),
                                                 ("handled", case.handled)) if v is not None)
    assert kind == expected, f"{case.what}: expected {expected} matching {pattern!r}, got {kind}: {text}"
    assert re.search(pattern, text), f"{case.what}: {text}"


def markdown_table(env: Env) -> str:
    """The corpus as docs/reliability.md shows it: what was given, the verdict, what a user sees."""
    rows = ["| # | group | bad input | verdict | what the user sees |", "|---|---|---|---|---|"]
    for i, case in enumerate(CASES, 1):
        kind, text = outcome(env, case)
        verdict = {"error": "error", "warnings": "flagged", "handled": "handled"}[kind]
        text = " ".join(text.replace(str(env.tmp), "…").replace(str(REAL), "…").replace("|", "\\|").split())
        rows.append(f"| {i} | {case.group} | {case.what.replace('|', '/')} | {verdict} | {text[:400]} |")
    return "\n".join(rows)


if __name__ == "__main__":
    import tempfile
    from totalcapture.model.builder.build import build_models
    from totalcapture.model.frank_model import FrankModel
    with tempfile.TemporaryDirectory() as tmp:
        print(markdown_table(Env(FrankModel.load(build_models(progress=False)["frank"]), Path(tmp))))

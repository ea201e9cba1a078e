"""`totalcapture track` on a rendered sequence: flow in every view, smoother than per-frame fits,
ids and files as `fit` writes them, a killed run resumes to the same results, a refinement that
smooths further, and bad input named."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from totalcapture.io.sequence_file import read_sequence
from totalcapture.pipeline.run_folder import params_from_fit, read_fit
from totalcapture.schemas import validate

FRAMES, CAMERAS, SEED = 14, 3, 1      # seed 1: the first frames move briskly


@pytest.fixture(scope="module")
def sequence(frank, ctx, tmp_path_factory) -> Path:
    from totalcapture.cli import main
    out = tmp_path_factory.mktemp("trackseq") / "seq"
    assert main(["studio", "sequence", "--out", str(out), "--frames", str(FRAMES), "--cameras", str(CAMERAS),
                 "--seed", str(SEED), "--quiet", "--model", str(frank.metadata["path"])]) == 0
    return out


def _args(sequence: Path, frank, out: Path, *extra: str) -> list[str]:
    return ["track", "--calibration", str(sequence / "calibration.json"), "--detections", str(sequence / "pose"),
            "--layout", "body25", "--videos", str(sequence / "videos"), "--out", str(out), "--no-meshes",
            "--overlays", "0", "--quiet", "--model", str(frank.metadata["path"]), *extra]


@pytest.fixture(scope="module")
def tracked(sequence, frank, tmp_path_factory) -> Path:
    from totalcapture.cli import main
    out = tmp_path_factory.mktemp("track") / "track"
    assert main(_args(sequence, frank, out)) == 0
    return out


def _params(frank, out: Path) -> np.ndarray:
    return np.stack([params_from_fit(frank, read_fit(out / "fits" / f"{f:06d}_p0.json")) for f in range(FRAMES)])


def _vertex_errors_and_acceleration(frank, out: Path, truth) -> tuple[float, float]:
    x = _params(frank, out)
    fitted = np.stack([frank.forward(p)[::7] for p in x])
    true = np.stack([truth.skin(frank, i)[::7] for i in range(FRAMES)])
    err = np.linalg.norm(fitted - true, axis=2).mean() * 1e3
    acc = lambda v: np.linalg.norm(v[2:] - 2 * v[1:-1] + v[:-2], axis=2)
    return float(err), float(np.abs(acc(fitted) - acc(true)).mean() * 1e3)


def test_track_writes_what_fit_writes_with_flow_in_every_view(tracked):
    summary = json.loads((tracked / "track.json").read_text())
    validate(summary, "track_summary", "track.json")
    validate(json.loads((tracked / "run.json").read_text()), "track_run", "run.json")
    assert summary["fits"] == FRAMES and summary["failed"] == 0
    (person,) = summary["people"]
    assert person["person"] == 0 and person["tracked"] == FRAMES - 1
    assert sorted(summary["views"]["used"]) == sorted(person["flow"]) and len(person["flow"]) == CAMERAS
    for f in range(1, FRAMES):
        frame = json.loads((tracked / "frames" / f"{f:06d}.json").read_text())
        validate(frame, "capture_frame", f"frame {f}")
        (p,) = frame["people"]
        assert p["warm_start"] and p["term_costs"]["flow"] > 0
        for cam, entry in p["flow"].items():
            assert entry["kept"] > 50, (f, cam, entry)                    # the person covers ~1/10 of a view
            assert entry["final_px"] < 4.0, (f, cam, entry)               # within the view's spread (~5 px: 2 px and 30 mm)
        validate(read_fit(tracked / "fits" / f"{f:06d}_p0.json"), "fit_result", f"fit {f}")
    assert (tracked / "flow" / f"{FRAMES - 1:06d}_p0.npz").is_file()


def test_track_is_smoother_than_per_frame_fits_and_no_less_accurate(sequence, tracked, frank, tmp_path):
    from totalcapture.pipeline.fit_capture import CaptureFitOptions
    from totalcapture.pipeline.run_capture import run_capture
    cold = tmp_path / "cold"
    run_capture(frank, cold, calibration=str(sequence / "calibration.json"), detections=str(sequence / "pose"),
                layout="body25", overlays=0, options=CaptureFitOptions(warm_start=False, write_meshes=False, progress=False))
    truth = read_sequence(sequence)
    err_track, acc_track = _vertex_errors_and_acceleration(frank, tracked, truth)
    err_cold, acc_cold = _vertex_errors_and_acceleration(frank, cold, truth)
    print(f"vertex error: track {err_track:.1f} mm, cold {err_cold:.1f} mm; acceleration error: "
          f"track {acc_track:.2f}, cold {acc_cold:.2f} mm/frame^2")
    assert acc_track < 0.6 * acc_cold
    assert err_track < 1.05 * err_cold


def test_a_killed_track_resumes_to_the_same_results(sequence, tracked, frank, tmp_path):
    out = tmp_path / "killed"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    proc = subprocess.Popen([sys.executable, "-m", "totalcapture.cli", *_args(sequence, frank, out)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        if len(list((out / "frames").glob("*.json"))) >= FRAMES // 2:
            break
        time.sleep(0.05)
    assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = len(list((out / "frames").glob("*.json")))
    assert FRAMES // 2 <= done < FRAMES
    from totalcapture.cli import main
    assert main(_args(sequence, frank, out)) == 0
    summary = json.loads((out / "track.json").read_text())
    assert summary["frames_resumed"] == done
    np.testing.assert_allclose(_params(frank, out), _params(frank, tracked), rtol=0, atol=1e-9)
    for f in range(1, FRAMES):
        a = json.loads((out / "frames" / f"{f:06d}.json").read_text())["people"][0]["flow"]
        b = json.loads((tracked / "frames" / f"{f:06d}.json").read_text())["people"][0]["flow"]
        assert {c: e["kept"] for c, e in a.items()} == {c: e["kept"] for c, e in b.items()}


def test_refine_smooths_the_track_and_keeps_it_on_the_person(sequence, tracked, frank, tmp_path):
    import shutil
    from totalcapture.cli import main
    out = tmp_path / "refined"
    shutil.copytree(tracked, out)
    assert main(_args(sequence, frank, out, "--refine")) == 0
    summary = json.loads((out / "track.json").read_text())
    assert summary["frames_resumed"] == FRAMES                       # the track itself was reused
    assert read_fit(out / "fits" / "000005_p0.json")["capture"]["refined"]
    truth = read_sequence(sequence)
    err_t, acc_t = _vertex_errors_and_acceleration(frank, tracked, truth)
    err_r, acc_r = _vertex_errors_and_acceleration(frank, out, truth)
    print(f"refine: vertex error {err_t:.1f} -> {err_r:.1f} mm, acceleration error {acc_t:.2f} -> {acc_r:.2f} mm/frame^2")
    assert acc_r < 0.8 * acc_t and err_r < 1.05 * err_t
    before = json.loads((tracked / "track.json").read_text())["people"][0]["keypoint_acceleration_mm"]
    assert summary["people"][0]["keypoint_acceleration_mm"] < 0.5 * before


def test_track_without_videos_and_bad_input_is_named(sequence, frank, tmp_path, capsys):
    from totalcapture.cli import main
    args = _args(sequence, frank, tmp_path / "novid")
    novid = args[:args.index("--videos")] + args[args.index("--videos") + 2:]
    assert main(novid + ["--frames", "0:4"]) == 1                 # OpenPose JSON carries no frame rate
    assert "give --fps" in capsys.readouterr().err
    assert main(novid + ["--frames", "0:4", "--fps", "30"]) == 0  # the temporal terms alone
    s = json.loads((tmp_path / "novid" / "track.json").read_text())
    assert s["fits"] == 4 and "views" not in s and not s["people"][0]["flow"]
    missing = tmp_path / "no_such_videos"
    bad = _args(sequence, frank, tmp_path / "bad", "--frames", "0:3")
    bad[bad.index("--videos") + 1] = str(missing)
    assert main(bad) == 1
    assert "no_such_videos" in capsys.readouterr().err
    with pytest.raises(ValueError, match="fps"):
        from totalcapture.pipeline.track_capture import track_capture
        from totalcapture.pipeline.people_frames import PeopleFrames
        track_capture(frank, PeopleFrames({}, "x"), tmp_path / "fps", None, 0.0)


def test_faulty_views_leave_their_flow_out_and_the_run_goes_on(sequence, frank, tmp_path, capsys):
    """Image folders: cam01 at another size, cam02 missing, cam03 ending early with a broken frame."""
    import cv2
    from totalcapture.cli import main
    folders = tmp_path / "images"
    for cam in ("cam01", "cam03"):
        cap = cv2.VideoCapture(str(sequence / "videos" / f"{cam}.mp4"))
        (folders / cam).mkdir(parents=True)
        for i in range(FRAMES if cam == "cam01" else 9):
            ok, image = cap.read()
            assert ok
            if cam == "cam01":
                image = cv2.resize(image, (320, 240))
            path = folders / cam / f"{i:06d}.png"
            if cam == "cam03" and i == 4:
                path.write_bytes(b"not a png")
            else:
                cv2.imwrite(str(path), image)
        cap.release()
    args = _args(sequence, frank, tmp_path / "out")
    args[args.index("--videos") + 1] = str(folders)
    assert main(args + ["--fps", "30"]) == 0
    err = capsys.readouterr().err
    assert "cam01" in err and "320x240" in err                     # the size, named
    assert "camera cam02: no video or image folder" in err
    assert "000004.png" in err and "cam03): 9 frames" in err              # broken, short
    s = json.loads((tmp_path / "out" / "track.json").read_text())
    assert s["fits"] == FRAMES and s["failed"] == 0
    assert s["views"]["used"] == ["cam03"]
    for f in range(1, FRAMES):
        flow = json.loads((tmp_path / "out" / "frames" / f"{f:06d}.json").read_text())["people"][0].get("flow", {})
        expected = ["cam03"] if f < 9 and f not in (4, 5) else []     # frame 4 unreadable: pairs 3-4 and 4-5 lost
        assert sorted(flow) == expected, (f, flow)

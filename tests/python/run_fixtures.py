"""Run folders for the export and report tests: a synthetic one (known motion, two people, failed
frames) and a real fit of the first frames of the Pose2Sim capture (with videos, so overlays)."""
from __future__ import annotations

from pathlib import Path

import pytest

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real"
P2S = REAL / "pose2sim_balancing"
needs_p2s = pytest.mark.skipif(not P2S.is_dir(), reason=f"real data not here: {P2S} (CI has ../shared/data/real)")

SYNTHETIC_FAILED = ((10, 0), (11, 0), (20, 1))


@pytest.fixture(scope="session")
def synthetic_run(frank, tmp_path_factory) -> Path:
    """40 frames at 30 fps, people 0 and 1; person 0 fails at frames 10 and 11, person 1 at 20."""
    from totalcapture.synthetic.run_folder import write_synthetic_run
    return write_synthetic_run(frank, tmp_path_factory.mktemp("run") / "syn", 40, people=(0, 1),
                               failed=SYNTHETIC_FAILED)


@pytest.fixture(scope="session")
def pose2sim_run(frank, tmp_path_factory) -> Path:
    """`totalcapture fit` on frames 0-11 of pose2sim_balancing (two people), one overlay frame."""
    from totalcapture.cli import main
    out = tmp_path_factory.mktemp("p2s") / "fit"
    rc = main(["fit", "--calibration", str(P2S / "Calib_qualisys.toml"), "--detections", str(P2S / "pose"),
               "--layout", "body25b", "--videos", str(P2S / "videos"), "--overlays", "1", "--frames", "0:12",
               "--out", str(out), "--model", str(frank.metadata["path"]), "--quiet"])
    assert rc == 0
    return out

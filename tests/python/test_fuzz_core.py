"""The extension fuzzed (tests/python/fuzz_core.py): every public entry of totalcapture._core
called with random arguments in worker subprocesses; a worker killed by a signal (a segfault,
an abort) or hanging fails the test, naming the call. TC_FUZZ_CALLS sets the count (CI: 10000;
20000 is the issue's measure: python tests/python/fuzz_core.py --calls 20000)."""
from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
import fuzz_core  # noqa: E402

CALLS = int(os.environ.get("TC_FUZZ_CALLS", "10000"))


def test_every_entry_has_generators_for_its_arguments():
    from totalcapture import _core
    entries = fuzz_core.public_entries(_core)
    names = {e.name for e in entries}
    # The introspection finds the module's functions, classes, methods and properties.
    for expected in ("load_model_file", "load_model", "LbsModel()", "LbsModel.forward", "LbsModel.vertices",
                     "FrankModel.load", "FrankModel.fit", "FrankModel.source_offset", "FitOptions()",
                     "FitOptions.body_sigma_m.set", "IcpOptions.replace", "FitOptions.__setstate__"):
        assert expected in names, expected
    assert fuzz_core.unknown_parameters(entries) == {}


def test_no_crash_in_random_calls(frank):
    report = fuzz_core.run(CALLS, seed=0, frank_path=str(frank.metadata["path"]))
    print(f"{report.calls} calls over {len(report.entries)} entries in {report.seconds:.1f} s; outcomes "
          f"{report.outcomes}")
    assert not report.crashes, f"crashes: {report.crashes[:5]}"
    assert not report.hangs, f"hangs: {report.hangs[:5]}"
    assert not report.system_errors, f"SystemErrors: {report.system_errors[:5]}"
    assert not report.generator_errors, f"generators that raised: {report.generator_errors[:5]}"
    assert sum(report.outcomes.values()) == CALLS - len(report.crashes) - len(report.hangs)
    # Every entry was called, and the generators' valid arguments reach past the checks.
    assert set(report.by_entry) == set(report.entries)
    for name in REACHED:
        assert report.by_entry[name].get("ok", 0) > 0, f"{name}: no call got past the argument checks"


REACHED = ("LbsModel()", "LbsModel.forward", "LbsModel.forward_with_jacobian", "FrankModel.forward",
           "FrankModel.fit", "FrankModel.closed_form_start", "FrankModel.keypoint_plausibility", "FrankModel.load",
           "load_model", "load_model_file", "track_frame", "visible_vertices", "depth_buffer")

"""Adam's build end to end on a tiny training set (2 studio people x 1 frame, K = 1, no real
captures): registered people onto their clouds, the model file, the cache (a finished build is
reused; a forced one reads the registered people back and writes the same bytes), a stale Adam
and a build whose registrations fail refused naming the file or the person (a diverging frame's
own error: test_adam_learning.py)."""
from __future__ import annotations

import hashlib
import json
import shutil

import numpy as np
import pytest

from totalcapture import ModelFileError


def tiny_options(**registration):
    from totalcapture.adam.options import AdamOptions, RegistrationOptions
    return AdamOptions(people=2, frames=1, heldout_people=0, components=1, regression_rounds=0, workers=1,
                       depth_scale=0.25, registration=RegistrationOptions(**registration))


def _sha(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def frank_path(real_models):
    from totalcapture.model.builder.build import build_models
    return build_models(progress=False)["frank"]


@pytest.fixture(scope="module")
def built(frank_path, tmp_path_factory):
    from totalcapture.adam.build import build_adam
    out = tmp_path_factory.mktemp("adam_build")
    path = build_adam(frank_path, tiny_options(), real_data=None, out_dir=out, progress=False)
    return path, _sha(path)


def test_the_build_registers_people_onto_their_clouds(built):
    from totalcapture.model.adam_model import AdamModel
    path, _ = built
    report = json.loads((path.parent / "adam_report.json").read_text())
    assert [p["seed"] for p in report["people"]] == [100_000, 100_001] and not report["failed"]
    for person in report["people"]:
        (frame,) = person["frames"]
        assert frame["flipped_triangles"] == 0
        assert frame["observed_fraction"] > 0.3
        # the displaced mesh lies on the person's points at the sensor noise's level (this small
        # studio's depth maps are a quarter of the sensors' size, their noise floor ~4.5 mm)
        assert frame["mesh_noisy_m"] < frame["noise_floor_m"] + 1e-3, frame
        assert frame["cloud_clean_m"] < 6e-3 and frame["mesh_clean_m"] < 6e-3, frame
    adam = AdamModel.load(path)
    assert adam.num_identity == 1 and adam.metadata["adam"]["training_people"] == [100_000, 100_001]
    assert set(adam.metadata["adam"]["regressors"].values()) == {"studio"}


def test_a_finished_build_is_reused_and_a_forced_one_is_byte_identical(built, frank_path, monkeypatch):
    from totalcapture.adam import build as build_module
    path, sha = built

    def no_registration(*args, **kwargs):
        raise AssertionError("a registration ran although every person is in the work folder")
    monkeypatch.setattr(build_module, "ProcessPoolExecutor", no_registration)
    assert build_module.build_adam(frank_path, tiny_options(), out_dir=path.parent, progress=False) == path
    build_module.build_adam(frank_path, tiny_options(), out_dir=path.parent, force=True, progress=False)
    assert _sha(path) == sha


def test_an_adam_of_another_frank_is_not_reused(built, frank_path, tmp_path):
    from totalcapture.adam.build import build_adam
    path, _ = built
    other = tmp_path / "frank.tcm"
    shutil.copy(frank_path, other)
    with open(other, "ab") as fh:
        fh.write(b"\0" * 8)
    with pytest.raises(ModelFileError, match=r"adam\.tcm: adam/frank_sha256: learned from another Frank"):
        build_adam(other, tiny_options(), out_dir=path.parent, progress=False)


def test_a_build_whose_registrations_diverge_names_the_person(frank_path, tmp_path, monkeypatch):
    from totalcapture.adam import build as build_module
    from totalcapture.adam.registration import RegistrationError

    def diverging(frank_path, assets, options, seeds, frames, work, say):
        return {}, {s: f"person {s} frame 0: registration diverged: the fit is 90 mm (median) from the cloud"
                    for s in seeds}
    monkeypatch.setattr(build_module, "register_people", diverging)
    with pytest.raises(RegistrationError, match=r"4 of the training people could not be registered; the first: "
                                                r"person 100000 frame 0: registration diverged"):
        build_module.build_adam(frank_path, tiny_options(), out_dir=tmp_path / "diverged", progress=False)
    assert not (tmp_path / "diverged" / "adam.tcm").exists()

"""Adam's model file and structure: a small Adam (Frank's own people's PCA on Adam's joint tree)
saved and loaded back byte for byte, its skinning inverted by the un-posing, a noiseless fit of it,
and the files refused with their name and field (wrong kind, damaged field, stale Adam)."""
from __future__ import annotations

import shutil

import numpy as np
import pytest

from totalcapture import ModelFileError


@pytest.fixture(scope="module")
def frank_path(real_models):
    from totalcapture.model.builder.build import build_models
    return build_models(progress=False)["frank"]


@pytest.fixture(scope="module")
def small_adam(frank, frank_path, tmp_path_factory):
    """(template, AdamModel loaded from its file, path): 8 of Frank's people, 3 components."""
    from totalcapture.model.adam_model import AdamModel, file_sha256
    from totalcapture.model.builder.adam_assembly import assemble_adam, frank_people_pca
    tmpl, pca = frank_people_pca(frank, samples=8, components=3)
    meta = {"source": frank.metadata.get("source"), "generator": "tests",
            "adam": {"frank_sha256": file_sha256(frank_path)}}
    path = tmp_path_factory.mktemp("adam") / "adam.tcm"
    assemble_adam(frank, tmpl, pca, {}, meta).save(path)
    return tmpl, AdamModel.load(path), path


def test_round_trip_is_byte_identical_and_keeps_every_array(small_adam, tmp_path):
    from totalcapture.model.adam_model import AdamModel
    _, adam, path = small_adam
    again = tmp_path / "again.tcm"
    adam.save(again)
    assert again.read_bytes() == path.read_bytes()
    back = AdamModel.load(again)
    for name in ("vertices", "faces", "parents", "joints", "skin_weights", "identity_basis", "expression_basis"):
        np.testing.assert_array_equal(getattr(back.lbs, name), getattr(adam.lbs, name), err_msg=name)
    np.testing.assert_array_equal(back.vertex_part, adam.vertex_part)
    assert back.pose_blocks == adam.pose_blocks and back.skin_vertices == adam.skin_vertices
    assert back.blocks == adam.blocks
    assert set(back.keypoint_regressors) == set(adam.keypoint_regressors)
    for c, reg in adam.keypoint_regressors.items():
        for a, b in zip(reg, back.keypoint_regressors[c]):
            np.testing.assert_array_equal(a, b)
    assert set(back.limits) == set(adam.limits)
    x = np.random.default_rng(3).normal(scale=0.2, size=adam.num_params)
    np.testing.assert_allclose(back.forward(x), adam.forward(x, reference=True), atol=1e-9, rtol=0)


def test_layout_has_one_tree_and_no_seams(frank, small_adam):
    tmpl, adam, _ = small_adam
    assert [n for n, _ in adam.pose_blocks] == ["body_pose", "face_pose", "left_hand_pose", "right_hand_pose"]
    assert [b["name"] for b in adam.blocks][-3:] == ["identity", "expression", "translation"]
    assert adam.num_identity == 3 and adam.lbs.num_expressions == 52
    assert adam.num_vertices == frank.num_vertices
    assert (adam.lbs.parents[1:] >= 0).all() and adam.lbs.parents[0] == -1      # one root
    rows = np.add.reduceat(adam.lbs.skin_weights, adam.lbs.skin_indptr[:-1])
    np.testing.assert_allclose(rows, 1.0, atol=1e-9)
    assert not hasattr(adam, "seams")


def test_unpose_inverts_the_skinning(frank, small_adam):
    from totalcapture.model.builder.adam_template import adam_pose, pose_rest, rest_joints, unpose
    tmpl, adam, _ = small_adam
    rng = np.random.default_rng(5)
    x = frank.zero_params()
    for name in ("body_pose", "face_pose", "left_hand_pose", "right_hand_pose", "expression"):
        x[frank.block(name)] = rng.normal(scale=0.3, size=frank.block(name).stop - frank.block(name).start)
    x[frank.block("translation")] = [0.1, -0.2, 0.05]
    pose = adam_pose(frank, tmpl, x)
    joints = rest_joints(frank, tmpl, x)
    rest = adam.lbs.vertices
    posed = pose_rest(tmpl, rest, joints, pose)
    assert np.abs(posed - rest).max() > 0.05                    # the pose moves the mesh
    np.testing.assert_allclose(unpose(tmpl, posed, joints, pose), rest, atol=1e-9)


def test_noiseless_fit_of_adam_lands_on_its_keypoints(small_adam):
    from totalcapture.fitting import fit_frame
    from totalcapture.model.keypoint_regressors import regress
    from totalcapture.synthetic.pose_sampler import SamplerOptions, sample_params
    _, adam, _ = small_adam
    conventions = ("body25", "hand21_left", "hand21_right", "face70")
    x = sample_params(adam, np.random.default_rng([4, 3]), SamplerOptions(identity_sd=1.0))
    v = adam.forward(x)
    clean = {c: regress(adam.keypoint_regressors[c], v) for c in conventions}
    kp = {c: np.concatenate([k, np.ones((len(k), 1))], axis=1) for c, k in clean.items()}
    r = fit_frame(adam, kp)
    err = np.concatenate([np.linalg.norm(r.keypoints[c] - clean[c], axis=1) for c in conventions])
    assert err.mean() < 2e-3, err.mean()


def test_a_part_model_is_refused_naming_the_file_and_kind(real_models, frank_path):
    from totalcapture.model.adam_model import AdamModel, load_fit_model
    body = frank_path.parent / "body.tcm"
    with pytest.raises(ModelFileError, match=r"body\.tcm: kind: .*not a learned"):
        AdamModel.load(body)
    with pytest.raises(ModelFileError, match=r"body\.tcm: kind: .*stitched model"):
        load_fit_model(body)
    assert type(load_fit_model(frank_path)).__name__ == "FrankModel"


def test_a_damaged_field_is_named(small_adam, tmp_path):
    from totalcapture.io.model_file import read_model_file, write_model_file
    from totalcapture.model.adam_model import AdamModel
    _, _, path = small_adam
    manifest, arrays = read_model_file(path)
    manifest = {k: v for k, v in manifest.items() if k not in ("arrays", "format", "format_version")}
    bad = dict(arrays, vertex_part=np.full(len(arrays["vertex_part"]), 7, dtype=np.int32))
    write_model_file(tmp_path / "bad_part.tcm", manifest, bad)
    with pytest.raises(ModelFileError, match=r"bad_part\.tcm: vertex_part: .*0\.\.3"):
        AdamModel.load(tmp_path / "bad_part.tcm")
    no_part = {k: v for k, v in arrays.items() if k != "vertex_part"}
    write_model_file(tmp_path / "no_part.tcm", manifest, no_part)
    with pytest.raises(ModelFileError, match=r"no_part\.tcm: arrays/vertex_part: missing"):
        AdamModel.load(tmp_path / "no_part.tcm")
    skewed = dict(manifest, adam={**manifest["adam"], "skin_vertices": 10 ** 7})
    write_model_file(tmp_path / "skin.tcm", skewed, arrays)
    with pytest.raises(ModelFileError, match=r"skin\.tcm: adam/skin_vertices"):
        AdamModel.load(tmp_path / "skin.tcm")


def test_an_adam_of_another_frank_is_refused(small_adam, frank_path, tmp_path):
    from totalcapture.model.adam_model import check_adam_source
    _, _, path = small_adam
    check_adam_source(path, frank_path)
    other = tmp_path / "frank.tcm"
    shutil.copy(frank_path, other)
    with open(other, "ab") as fh:     # other bytes: another build of Frank
        fh.write(b"\0" * 8)
    with pytest.raises(ModelFileError, match=r"adam\.tcm: adam/frank_sha256: learned from another Frank"):
        check_adam_source(path, other)


def _adam_frame(adam, tmp_path):
    from totalcapture.io.frame_file import write_frame
    from totalcapture.model.keypoint_regressors import regress
    from totalcapture.synthetic.pose_sampler import SamplerOptions, sample_params
    x = sample_params(adam, np.random.default_rng([9, 3]), SamplerOptions(identity_sd=1.0))
    v = adam.forward(x)
    kp = {c: np.concatenate([regress(adam.keypoint_regressors[c], v),
                             np.ones((len(adam.keypoint_regressors[c][0]) - 1, 1))], axis=1)
          for c in ("body25", "hand21_left", "hand21_right", "face70")}
    path = tmp_path / "frame.json"
    write_frame(path, kp, frame=9)
    return path


def test_cli_and_cpp_binary_fit_adam_alike(small_adam, tmp_path):
    import json
    import subprocess
    from pathlib import Path
    from totalcapture.cli import main
    _, adam, path = small_adam
    frame = _adam_frame(adam, tmp_path)
    py_out, cpp_out = tmp_path / "py.json", tmp_path / "cpp.json"
    assert main(["fit", "--frame", str(frame), "--out", str(py_out), "--model", str(path)]) == 0
    binary = shutil.which("fit_frame") or next(iter(Path(__file__).resolve().parents[2].glob("build/*/fit_frame")), None)
    if binary is None:
        pytest.skip("the C++ fit_frame binary is not built (cmake --build build)")
    subprocess.run([str(binary), "--model", str(path), "--frame", str(frame), "--out", str(cpp_out)],
                   check=True, capture_output=True)
    a, b = json.loads(py_out.read_text()), json.loads(cpp_out.read_text())
    assert set(a["parameters"]) == {"body_pose", "face_pose", "left_hand_pose", "right_hand_pose", "identity",
                                    "expression", "translation"}
    for block in a["parameters"]:
        np.testing.assert_allclose(a["parameters"][block], b["parameters"][block], atol=1e-9)


def test_cli_fit_refuses_a_part_model_naming_the_flag_and_file(small_adam, frank_path, tmp_path, capsys):
    from totalcapture.cli import main
    _, adam, _ = small_adam
    frame = _adam_frame(adam, tmp_path)
    body = frank_path.parent / "body.tcm"
    assert main(["fit", "--frame", str(frame), "--out", str(tmp_path / "out.json"), "--model", str(body)]) == 1
    assert f"--model {body}: kind: is 'part'" in capsys.readouterr().err
    assert not (tmp_path / "out.json").exists()

"""The .tcm container: round trip, and refusal of damaged files with the file and field named."""
from __future__ import annotations

import json
import struct

import numpy as np
import pytest

from totalcapture import ModelFileError, PartModel
from totalcapture.io.model_file import read_model_file


def test_round_trip(tmp_path, random_model):
    path = tmp_path / "m.tcm"
    random_model.save(path)
    back = PartModel.load(path)
    for name in ("vertices", "faces", "parents", "joints", "skin_indptr", "skin_joints",
                 "skin_weights", "identity_basis", "identity_joint_basis", "expression_basis"):
        np.testing.assert_array_equal(getattr(back, name), getattr(random_model, name))
    assert back.joint_names == random_model.joint_names
    assert back.expression_names == random_model.expression_names
    assert back.metadata["units"] == "metre" and back.metadata["axes"]["up"] == "+Z"


def _damaged(tmp_path, random_model, mutate):
    path = tmp_path / "m.tcm"
    random_model.save(path)
    data = bytearray(path.read_bytes())
    data = mutate(data)
    path.write_bytes(bytes(data))
    return path


def _manifest_edit(edit):
    def mutate(data):
        mlen, blen = struct.unpack_from("<QQ", data, 8)
        man = json.loads(bytes(data[24:24 + mlen]))
        edit(man)
        text = json.dumps(man).encode()
        text += b" " * (-len(text) % 8)
        return bytearray(data[:8]) + struct.pack("<QQ", len(text), blen) + text + data[24 + mlen:]
    return mutate


@pytest.mark.parametrize("mutate, field", [
    (lambda d: d[: len(d) - 5], "length"),
    (lambda d: b"NOTAMODL" + d[8:], "magic"),
    (lambda d: d[:-1] + bytes([d[-1] ^ 0xFF]), "arrays/expression_basis"),
    (_manifest_edit(lambda m: m.update(format_version=[1, 7])), "format_version"),
    (_manifest_edit(lambda m: m.update(format_version=[2, 0])), "format_version"),
    (_manifest_edit(lambda m: m["arrays"]["joints"].update(shape=[3, 7])), "arrays/joints"),
    (_manifest_edit(lambda m: m["arrays"]["joints"].update(shape=[7, 4])), "arrays/joints"),
    (_manifest_edit(lambda m: m["arrays"]["faces"].update(dtype="<f8")), "arrays/faces"),
    (_manifest_edit(lambda m: m.update(units="centimetre")), "units"),
    (_manifest_edit(lambda m: m.pop("joint_names")), "(top level)"),
    (_manifest_edit(lambda m: m["identity"].update(count=9)), "identity/count"),
])
def test_damaged_files_are_refused(tmp_path, random_model, mutate, field):
    path = _damaged(tmp_path, random_model, mutate)
    with pytest.raises(ModelFileError) as err:
        PartModel.load(path)
    assert str(path) in str(err.value)
    assert field in str(err.value), str(err.value)


def test_missing_file_named(tmp_path):
    with pytest.raises(ModelFileError, match="nope.tcm"):
        read_model_file(tmp_path / "nope.tcm")


def test_bad_model_refused_on_save_without_leaving_a_file(tmp_path, random_model):
    random_model.skin_weights = random_model.skin_weights * 1.5
    path = tmp_path / "bad.tcm"
    with pytest.raises(ValueError, match="skin_weights"):
        random_model.save(path)
    assert not path.exists() and not list(tmp_path.iterdir())

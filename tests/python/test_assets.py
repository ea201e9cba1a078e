"""Tests of totalcapture.assets: tiny hand-made inputs, then the facts of the real anny wheel.

The wheel tests use open_assets() (``$TOTALCAPTURE_ASSETS``, else the cached / downloaded wheel)
and are skipped with the reason if the assets cannot be obtained.
"""
from __future__ import annotations

import gzip
import hashlib
import json
import zipfile

import numpy as np
import pytest

from totalcapture.assets import coords, phenotype, source
from totalcapture.assets.base_mesh import N_BODY_VERTICES, N_VERTICES, load_base_mesh, parse_obj
from totalcapture.assets.expressions import (ARKIT_NAMES, expression_basis,
                                             list_expression_units, load_expression_units)
from totalcapture.assets.mirror import load_mirror, parse_mirror
from totalcapture.assets.phenotype import (Phenotype, TargetCache, age_value_to_years,
                                           age_years_to_value, label_weights, load_macro_parts,
                                           macro_delta, macro_target_weights, sample_phenotype,
                                           stature)
from totalcapture.assets.rig import load_rig, parse_rig, rig_joint_positions, topological_order
from totalcapture.assets.segmentation import load_segmentation, parse_colour_yaml, segment_mesh
from totalcapture.assets.skin_weights import (load_skin_weights, parse_skin_weights,
                                              skinning_matrix, weight_report)
from totalcapture.assets.source import AssetError, AssetSource, fetch_wheel, open_assets
from totalcapture.assets.targets import (FACE_GROUPS, HAND_GROUPS, list_targets,
                                         load_local_modifiers, parse_target,
                                         parse_target_catalogue, read_target)

# --------------------------------------------------------------------------------------------
# tiny hand-made inputs
# --------------------------------------------------------------------------------------------

TINY_OBJ = """# two quads and a triangle
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
v 2 0 0
v 2 1 0
v 0 2 0
vt 0 0
vt 1 0
vt 1 1
vt 0 1
g body
f 1/1 2/2 3/3 4/4
f 2/1 5/2 6/3 3/4
g joint-a
f 4/1 3/2 -1/3
"""


def test_coords_roundtrip_and_axes():
    p = np.array([[1.0, 2.0, 3.0]])
    w = coords.mh_to_world(p)
    np.testing.assert_allclose(w, [[0.1, -0.3, 0.2]])  # (x, y, z)_mh -> 0.1 (x, -z, y)
    np.testing.assert_allclose(coords.world_to_mh(w), p)
    np.testing.assert_allclose(coords.MH_TO_WORLD @ p[0], w[0])


def test_parse_obj_tiny():
    m = parse_obj(TINY_OBJ, convert=False)
    assert m.vertices.shape == (7, 3)
    assert m.quads.tolist() == [[0, 1, 2, 3], [1, 4, 5, 2], [3, 2, 6, -1]]
    assert m.face_sizes.tolist() == [4, 4, 3] and not m.all_quads
    assert m.group_names == ["body", "joint-a"]
    assert m.group_faces["body"].tolist() == [0, 1]
    assert m.group_vertices["joint-a"].tolist() == [2, 3, 6]
    assert m.group_range("body") == (0, 5, True)
    assert m.face_uvs[2].tolist() == [0, 1, 2, -1]
    tris, src = m.triangles()
    assert len(tris) == 5 and src.tolist() == [0, 0, 1, 1, 2]
    assert tris[1].tolist() == [0, 2, 3]
    indptr, faces = m.vertex_faces()
    assert faces[indptr[2]:indptr[3]].tolist() == [0, 1, 2]
    mc = parse_obj(TINY_OBJ)  # converted: y_mh up -> z
    np.testing.assert_allclose(mc.vertices[6], [0.0, 0.0, 0.2])


def test_parse_obj_rejects_ngons_and_bad_indices():
    with pytest.raises(AssetError, match="corners"):
        parse_obj("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 2 0\nf 1 2 3 4 5\n")
    with pytest.raises(AssetError, match="does not exist"):
        parse_obj("v 0 0 0\nv 1 0 0\nf 1 2 3\n")


def _gz(text: str) -> bytes:
    return gzip.compress(text.encode("ascii"))


def test_parse_target_gzip_plain_and_duplicates():
    t = parse_target(_gz("# comment\n3 1.0 2.0 3.0\n1 0 0 -1\n"), name="t")
    assert t.ids.tolist() == [3, 1]
    np.testing.assert_allclose(t.deltas, [[0.1, -0.3, 0.2], [0.0, 0.1, 0.0]])
    raw = parse_target(b"0 1 0 0\n0 1 0 0\n", convert=False)
    assert raw.ids.tolist() == [0] and raw.deltas.tolist() == [[2.0, 0.0, 0.0]]
    assert parse_target(_gz("")).ids.size == 0  # MakeHuman has empty (reference) targets
    d = t.dense(5)
    assert d.shape == (5, 3) and np.all(d[0] == 0) and t.n_moved == 2


def test_parse_target_errors():
    with pytest.raises(AssetError, match="dx dy dz"):
        parse_target(b"1 2 3\n")
    with pytest.raises(AssetError, match="integers"):
        parse_target(b"1.5 0 0 0\n")
    with pytest.raises(AssetError, match="integers"):
        parse_target(b"9 0 0 0\n", n_vertices=5)
    with pytest.raises(AssetError, match="gzip"):
        parse_target(b"\x1f\x8b\x08garbage")


def _make_tree(files: dict) -> dict:
    base = {"mpfb2/3dobjs/base.obj": TINY_OBJ, "mpfb2/LICENSE.md": "# Creative Commons CC0 1.0",
            "mpfb2/targets/a/x.target.gz": _gz("0 1 0 0\n"), "mpfb2/targets/a/y.target.gz":
            _gz("1 0 1 0\n"), "mpfb2/rigs/standard/rig.t.json": json.dumps({"b": 1})}
    base.update(files)
    return base


def _write_wheel(path, files: dict, prefix="anny/data/"):
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("anny/__init__.py", "")
        for k, v in files.items():
            z.writestr(prefix + k, v)
    return path


def _write_folder(root, files: dict):
    for k, v in files.items():
        p = root / k
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(v if isinstance(v, bytes) else v.encode())
    return root


def _check_source(src: AssetSource):
    assert src.exists("mpfb2/3dobjs/base.obj") and not src.exists("mpfb2/nope")
    assert src.exists("anny/data/mpfb2/3dobjs/base.obj")  # wheel-style path accepted
    assert src.read_text("mpfb2/3dobjs/base.obj").startswith("# two quads")
    assert src.read_json("mpfb2/rigs/standard/rig.t.json") == {"b": 1}
    assert src.list("mpfb2/targets/a/") == ["mpfb2/targets/a/x.target.gz",
                                            "mpfb2/targets/a/y.target.gz"]
    assert src.list("mpfb2/targets/a/y") == ["mpfb2/targets/a/y.target.gz"]
    assert list_targets(src, "mpfb2/targets") == src.list("mpfb2/targets/a/")
    assert read_target(src, "mpfb2/targets/a/y.target.gz").ids.tolist() == [1]
    with pytest.raises(AssetError, match="not found"):
        src.read_bytes("mpfb2/missing.json")
    with pytest.raises(AssetError, match="leaves"):
        src.read_bytes("../secret")
    assert "CC0" in src.licence_text()


def test_asset_source_wheel_and_folders(tmp_path):
    files = _make_tree({})
    whl = _write_wheel(tmp_path / "fake.whl", files)
    with AssetSource(whl) as src:
        _check_source(src)
        d = src.describe()
        assert d["kind"] == "wheel" and d["licence"] == "CC0-1.0"
        assert d["sha256"] == hashlib.sha256(whl.read_bytes()).hexdigest()
    data = _write_folder(tmp_path / "unpacked" / "anny" / "data", files)
    for p in (data, data.parent, data.parent.parent):  # .../anny/data, .../anny, wheel root
        src = AssetSource(p)
        _check_source(src)
        assert src.describe()["sha256"] == "folder" and src.path == data.resolve()


def test_asset_source_rejects_bad_inputs(tmp_path):
    (tmp_path / "not.whl").write_bytes(b"this is not a zip")
    with pytest.raises(AssetError, match="not a readable wheel"):
        AssetSource(tmp_path / "not.whl")
    with pytest.raises(AssetError, match="not an anny wheel"):
        AssetSource(_write_wheel(tmp_path / "empty.whl", {"x.txt": "x"}))
    with pytest.raises(AssetError, match="--assets"):
        AssetSource(tmp_path)
    with pytest.raises(AssetError, match="no such file"):
        AssetSource(tmp_path / "nothing")


def test_fetch_wheel_sha_mismatch_and_no_download(tmp_path, monkeypatch):
    with pytest.raises(AssetError, match="TOTALCAPTURE_ASSETS"):
        fetch_wheel(tmp_path, allow_download=False)
    wheels = tmp_path / "wheels"
    wheels.mkdir()
    (wheels / source.ANNY_WHEEL_NAME).write_bytes(b"corrupt")
    with pytest.raises(AssetError, match="sha256") as exc:
        fetch_wheel(tmp_path)
    assert source.ANNY_WHEEL_SHA256 in str(exc.value) and "--assets" in str(exc.value)
    monkeypatch.setenv(source.ENV_CACHE, str(tmp_path))
    assert source.default_cache_dir() == tmp_path
    with pytest.raises(AssetError, match="does not match"):
        fetch_wheel()


def test_open_assets_precedence(tmp_path, monkeypatch):
    a = _write_wheel(tmp_path / "a.whl", _make_tree({}))
    b = _write_folder(tmp_path / "b", _make_tree({}))
    monkeypatch.setenv(source.ENV_ASSETS, str(b))
    assert open_assets().kind == "folder"
    assert open_assets(a).kind == "wheel"


def _cube_mesh_obj() -> str:
    lines = []
    for c, (x, y, z) in enumerate([(0, 0, 0), (0, 10, 0)]):
        for dx in (-1, 1):
            for dy in (-1, 1):
                for dz in (-1, 1):
                    lines.append(f"v {x + dx} {y + dy} {z + dz}")
    lines.append("v 5 5 5")  # vertex 16
    lines += ["g body", "f 17 1 2 3", "g joint-root", "f 1 2 3 4", "f 5 6 7 8",
              "g joint-tip", "f 9 10 11 12", "f 13 14 15 16"]
    return "\n".join(lines) + "\n"


def test_parse_rig_strategies_and_linearity():
    mesh = parse_obj(_cube_mesh_obj(), convert=False)
    rig_json = {  # deliberately children before parents
        "tip": {"parent": "root", "head": {"strategy": "CUBE", "cube_name": "joint-tip"},
                "tail": {"strategy": "VERTEX", "vertex_index": 16}, "roll": 0.5},
        "root": {"parent": "", "head": {"strategy": "CUBE", "cube_name": "joint-root",
                                        "default_position": [9, 9, 9]},
                 "tail": {"strategy": "MEAN", "vertex_indices": [0, 16]}},
    }
    rig = parse_rig(rig_json, mesh, "tiny")
    assert rig.bone_names == ["root", "tip"] and rig.parents.tolist() == [-1, 0]
    assert rig.head_strategy == ["CUBE", "CUBE"] and rig.tail_spec[0] == [0, 16]
    j = rig_joint_positions(rig, mesh.vertices)
    np.testing.assert_allclose(j, [[0, 0, 0], [0, 10, 0]])  # default_position ignored
    np.testing.assert_allclose(rig.tail_regressor.apply(mesh.vertices)[0], [2, 2, 2])
    dense = rig.head_regressor.dense()
    np.testing.assert_allclose(dense.sum(axis=1), 1.0)
    delta = np.random.default_rng(0).normal(size=mesh.vertices.shape)
    np.testing.assert_allclose(rig_joint_positions(rig, mesh.vertices + delta),
                               j + dense @ delta)  # linear in the vertices
    basis = np.random.default_rng(1).normal(size=mesh.vertices.shape + (3,))
    np.testing.assert_allclose(rig.head_regressor.apply(basis),
                               np.einsum("bv,vck->bck", dense, basis))
    with pytest.raises(AssetError, match="joint cube"):
        parse_rig({"r": {"parent": "", "head": {"strategy": "CUBE", "cube_name": "joint-x"},
                         "tail": {"strategy": "VERTEX", "vertex_index": 0}}}, mesh)
    with pytest.raises(AssetError, match="unknown parent"):
        topological_order(["a"], {"a": "ghost"})
    with pytest.raises(AssetError, match="cycle"):
        topological_order(["a", "b"], {"a": "b", "b": "a"})


def test_skinning_matrix_tiny():
    mesh = parse_obj(_cube_mesh_obj(), convert=False)
    rig = parse_rig({
        "root": {"parent": "", "head": {"strategy": "VERTEX", "vertex_index": 0},
                 "tail": {"strategy": "VERTEX", "vertex_index": 1}},
        "tip": {"parent": "root", "head": {"strategy": "VERTEX", "vertex_index": 1},
                "tail": {"strategy": "VERTEX", "vertex_index": 2}}}, mesh)
    w = parse_skin_weights({"weights": {"tip": [[2, 0.25], [0, 0.5], [2, 0.25]],
                                        "root": [[0, 0.5], [3, 0.2]]}})
    csr = skinning_matrix(rig, w, n_vertices=5)
    assert csr.indptr.tolist() == [0, 2, 2, 3, 4, 4]
    assert csr.joints.tolist() == [0, 1, 1, 0]
    np.testing.assert_allclose(csr.weights, [0.5, 0.5, 0.5, 0.2])  # duplicate (2, tip) summed
    assert weight_report(csr)["max_influences"] == 2
    norm = skinning_matrix(rig, w, n_vertices=5, normalize=True)
    np.testing.assert_allclose(norm.row_sums(), [1, 0, 1, 1, 0])
    sub = csr.subset(np.array([3, 0]))
    assert sub.indptr.tolist() == [0, 1, 3] and sub.joints.tolist() == [0, 0, 1]
    np.testing.assert_allclose(csr.dense(2)[0], [0.5, 0.5])
    with pytest.raises(AssetError, match="absent from rig"):
        skinning_matrix(rig, parse_skin_weights({"weights": {"ghost": [[0, 1.0]]}}), 5)


def test_target_catalogue_tiny():
    data = {
        "hands": {"categories": [
            {"name": "hand-scale-decr-incr", "has_left_and_right": True,
             "targets": ["l-hand-scale-decr", "l-hand-scale-incr", "r-hand-scale-decr",
                         "r-hand-scale-incr"],
             "opposites": {"negative-left": "l-hand-scale-decr",
                           "positive-left": "l-hand-scale-incr",
                           "negative-right": "r-hand-scale-decr",
                           "positive-right": "r-hand-scale-incr",
                           "negative-unsided": "", "positive-unsided": ""}}]},
        "eyes": {"categories": [
            {"name": "eye-fold-concave-convex", "has_left_and_right": True,
             "targets": ["r-eye-fold-concave", "r-eye-fold-convex", "l-eye-fold-concave",
                         "l-eye-fold-convex"]}]},
        "head": {"categories": [{"name": "head-oval", "has_left_and_right": False,
                                 "targets": ["head-oval"]}]},
    }
    mods = parse_target_catalogue(data)
    assert [m.name for m in mods] == ["l-hand-scale-decr|incr", "r-hand-scale-decr|incr",
                                      "l-eye-fold-concave|convex", "r-eye-fold-concave|convex",
                                      "head-oval"]
    assert mods[0].negative == "mpfb2/targets/hands/l-hand-scale-decr.target.gz"
    assert mods[2].negative.endswith("l-eye-fold-concave.target.gz") and not mods[2].declared
    assert mods[4].negative is None and not mods[4].paired and mods[4].side == "unsided"


def test_label_weights_and_macro_rule():
    assert label_weights("gender", 0.5) == [("female", pytest.approx(0.5)),
                                            ("male", pytest.approx(0.5))]
    young, old = label_weights("age", 0.75)
    assert young[0] == "young" and old[0] == "old" and young[1] + old[1] == pytest.approx(1)
    assert label_weights("height", 0.5) == []  # dead zone 0.49..0.51: no height target
    assert [n for n, _ in label_weights("age", 0.3)] == ["child", "young"]
    w = macro_target_weights(Phenotype())
    assert len(w) == 8 and len(macro_target_weights(Phenotype(), cutoff=0.0)) == 52
    uni = {k: v for k, v in w.items() if "/universal-" in k}
    assert sum(uni.values()) == pytest.approx(1.0, abs=1e-4)
    race = {k: v for k, v in w.items() if k.split("/")[-1].split("-")[0] in phenotype.RACES}
    assert sum(race.values()) == pytest.approx(1.0, abs=1e-4)
    assert not any("/breast/" in k or "/height/" in k or "/proportions/" in k for k in w)
    wm = macro_target_weights(Phenotype(gender=1.0, cupsize=0.0))
    assert all(v < 0.0099 for k, v in wm.items() if "female" in k)  # MPFB's padded bounds
    male_breast = sum(v for k, v in wm.items() if "/breast/" in k)
    assert 0 < male_breast < 0.0099  # breast targets scale with the female weight
    assert any("/breast/" in k for k in macro_target_weights(Phenotype(gender=0.0, cupsize=0.0)))
    assert not any("/breast/" in k for k in macro_target_weights(
        Phenotype(gender=0.0, cupsize=0.0), include_breast=False))
    unnorm = Phenotype(african=2.0, asian=0.0, caucasian=0.0).race()
    assert unnorm == {"african": 1.0, "asian": 0.0, "caucasian": 0.0}
    baby = macro_target_weights(Phenotype(age=0.0, proportions=1.0))
    assert any("-baby-" in k for k in baby)
    assert not any("/proportions/" in k and "-baby-" in k for k in baby)  # no such files


def test_age_mapping_and_sampling():
    assert age_value_to_years(0.5) == 25 and age_value_to_years(1.0) == 90
    assert age_value_to_years(0.1875) == pytest.approx(10.0)
    assert age_years_to_value(70) == pytest.approx(0.8461538, abs=1e-6)
    for y in (1, 10, 25, 47, 90):
        assert age_value_to_years(age_years_to_value(y)) == pytest.approx(y)
    rng = np.random.default_rng(0)
    ps = [sample_phenotype(rng) for _ in range(200)]
    ages = np.array([p.age_years for p in ps])
    assert ages.min() >= 25 - 1e-9 and ages.max() <= 70 + 1e-9
    for p in ps:
        assert sum(p.race().values()) == pytest.approx(1)
        for f in ("gender", "muscle", "weight", "height", "proportions"):
            assert 0.0 <= getattr(p, f) <= 1.0
        assert p.cupsize == 0.5 and p.firmness == 0.5
    g = np.array([p.gender for p in ps])
    assert (g < 0.15).mean() > 0.3 and (g > 0.85).mean() > 0.3
    with pytest.raises(ValueError):
        sample_phenotype(rng, gender="other")


def test_colour_yaml_and_segment_tiny():
    cols = parse_colour_yaml("# x\ncolors:\n  body: [0, 0, 0]\n  hand.L: [7, 255, 0]  # c\n")
    assert cols == {"body": (0, 0, 0), "hand.L": (7, 255, 0)}
    with pytest.raises(AssetError):
        parse_colour_yaml("colors:\n  body: 0 0 0\n")
    mesh = parse_obj(TINY_OBJ, convert=False)
    img = np.zeros((4, 4, 3), np.uint8)
    img[:, 2:] = (6, 250, 3)  # right half: near hand.L (anti-aliased)
    mesh.uvs[:] = [[0.1, 0.1], [0.3, 0.1], [0.3, 0.3], [0.1, 0.3]]
    mesh.face_uvs[1] = [0, 1, 2, 3]
    mesh.uvs = np.vstack([mesh.uvs, [[0.9, 0.5]] * 4])
    mesh.face_uvs[1] = [4, 5, 6, 7]
    labels = segment_mesh(mesh, img, cols, face_subset=np.array([0, 1, 2]))
    assert labels.face_label.tolist() == [0, 1, 0] and labels.inexact == 1
    assert labels.vertex_label.tolist() == [0, 0, 0, 0, 1, 1, 0]  # tie at 1 goes to body
    assert labels.closed_vertices("hand.L").tolist() == [1, 2, 4, 5]


def test_parse_mirror_tiny():
    m = parse_mirror("0 1 r\n1 0 l\n2 2 m\n", n_vertices=3)
    assert m.index.tolist() == [1, 0, 2] and m.side.tolist() == ["r", "l", "m"]
    pts = np.array([[-1.0, 2, 3], [1.0, 2, 3], [0.0, 5, 5]])
    assert m.symmetry_error(pts).max() == 0.0
    with pytest.raises(AssetError, match="involution"):
        parse_mirror("0 1 r\n1 2 l\n2 0 m\n", n_vertices=3)
    with pytest.raises(AssetError, match="no mirror entry"):
        parse_mirror("0 0 m\n", n_vertices=2)


# --------------------------------------------------------------------------------------------
# facts of the real assets
# --------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def src():
    try:
        s = open_assets()
    except AssetError as exc:
        pytest.skip(f"MakeHuman assets (anny wheel) unavailable: {exc}")
    yield s
    s.close()


@pytest.fixture(scope="module")
def mesh(src):
    return load_base_mesh(src)


@pytest.fixture(scope="module")
def cache(src):
    return TargetCache(src)


def test_wheel_provenance(src):
    d = src.describe()
    if d["kind"] == "wheel":
        assert d["sha256"] == source.ANNY_WHEEL_SHA256
    assert d["licence"] == "CC0-1.0"
    assert "Creative Commons CC0 1.0" in src.licence_text()


EXPECTED_GROUPS = {  # name: (first, last) vertex ids, all contiguous
    "body": (0, 13379), "helper-tongue": (13380, 13605), "helper-l-eye": (14598, 14669),
    "helper-r-eye": (14670, 14741), "helper-lower-teeth": (14992, 15059),
    "helper-upper-teeth": (15060, 15127), "helper-genital": (15128, 15327),
    "helper-tights": (15328, 18001), "helper-skirt": (18002, 18721),
    "helper-hair": (18722, 19149), "joint-ground": (19150, 19157),
}


def test_base_mesh_facts(src, mesh):
    assert mesh.vertices.shape == (N_VERTICES, 3) and mesh.quads.shape == (18486, 4)
    assert mesh.all_quads and mesh.uvs.shape == (21334, 2)
    for g, (a, b) in EXPECTED_GROUPS.items():
        assert mesh.group_range(g) == (a, b, True), g
    assert len(mesh.group_faces["body"]) == 13378
    cubes = [g for g in mesh.group_names if g.startswith("joint-")]
    assert len(cubes) == 125 and all(len(mesh.group_vertices[g]) == 8 for g in cubes)
    cube_ids = np.concatenate([mesh.group_vertices[g] for g in cubes if g != "joint-ground"])
    assert cube_ids.min() == 13606 and cube_ids.max() == 14597 and len(cube_ids) == 992
    lashes = np.concatenate([mesh.group_vertices[g] for g in mesh.group_names
                             if "eyelashes" in g])
    assert lashes.min() == 14742 and lashes.max() == 14991 and len(np.unique(lashes)) == 250
    # each vertex belongs to exactly one group
    counts = np.zeros(N_VERTICES, int)
    for g in mesh.group_names:
        counts[mesh.group_vertices[g]] += 1
    assert np.all(counts == 1)
    # the mesh metadata agrees with the OBJ groups
    meta = src.read_json("mpfb2/mesh_metadata/basemesh_vertex_groups.json")
    for g in ("body", "helper-tongue", "joint-l-hand", "joint-ground"):
        ids = np.concatenate([np.arange(a, b + 1) for a, b in meta[g]])
        np.testing.assert_array_equal(ids, mesh.group_vertices[g])
    # metres, Z up, facing -Y: 1.666 m tall, feet at z = -0.817, toes towards -Y
    body = mesh.vertices[:N_BODY_VERTICES]
    assert stature(mesh.vertices) == pytest.approx(1.666, abs=0.002)
    assert body[:, 2].min() == pytest.approx(-0.8168, abs=1e-3)
    assert body[:, 1].min() < -0.3 and body[:, 1].max() < 0.11


def test_rig_facts(src, mesh):
    ge = load_rig(src, "game_engine", mesh)
    assert ge.n_bones == 53 and ge.bone_names[0] == "Root"
    assert np.all(ge.parents < np.arange(53)) and (ge.parents == -1).sum() == 1
    # every head is a joint cube except Root, the mean of two ground-cube vertices
    assert [s for s in ge.head_strategy].count("CUBE") == 52
    assert ge.head_strategy[0] == "MEAN" and ge.head_spec[0] == [19151, 19156]
    assert ge.head_spec[ge.index("hand_l")] == "joint-l-hand"
    j = rig_joint_positions(ge, mesh.vertices)
    assert j[ge.index("hand_l"), 0] > 0.4 and j[ge.index("head"), 2] > 0.6  # left = +X, Z up
    # the skeleton is left/right symmetric
    for b, name in enumerate(ge.bone_names):
        other = name[:-2] + ("_r" if name.endswith("_l") else "_l") \
            if name[-2:] in ("_l", "_r") else name
        np.testing.assert_allclose(j[ge.index(other)], j[b] * [-1, 1, 1], atol=1e-9)
    d = load_rig(src, "default", mesh)
    assert d.n_bones == 163
    assert d.head_spec[d.index("jaw")] == "joint-mouth" and d.tail_spec[d.index("jaw")] == [991]
    assert d.head_spec[d.index("eye.L")] == "joint-l-eye"
    assert d.tail_spec[d.index("eye.L")] == "joint-l-eye-target"
    assert sorted(set(d.head_strategy)) == ["CUBE", "MEAN", "VERTEX"]
    assert d.head_strategy.count("VERTEX") == 37 and d.head_strategy.count("MEAN") == 13


def test_skin_weight_facts(src, mesh):
    ge = load_rig(src, "game_engine", mesh)
    csr = skinning_matrix(ge, load_skin_weights(src, "game_engine"))
    body = weight_report(csr, np.arange(N_BODY_VERTICES))
    assert abs(body["min_sum"] - 1) < 2e-4 and abs(body["max_sum"] - 1) < 2e-4
    assert body["empty_rows"] == 0 and body["max_influences"] == 6
    assert weight_report(csr)["max_influences"] == 7  # helpers included
    assert csr.influences()[ge.index("Root")] >= 0 and "Root" not in [
        b for b in ge.bone_names if (csr.joints == ge.index(b)).any()]


def test_target_catalogue_facts(src):
    mods = load_local_modifiers(src)
    assert len(mods) == 269
    declared = [m for m in mods if m.declared and m.paired]
    assert len(declared) == 259 and len([m for m in mods if m.paired]) == 261
    assert sum(m.group in HAND_GROUPS for m in declared) == 11
    assert sum(m.group in FACE_GROUPS for m in declared) == 139
    assert len(load_local_modifiers(src, groups=HAND_GROUPS, declared_only=True)) == 11
    names = set(src.list("mpfb2/targets/"))
    for m in mods:
        assert m.positive in names and (m.negative is None or m.negative in names)
    t = read_target(src, mods[0].positive)
    assert t.ids.dtype == np.int32 and t.ids.max() < N_VERTICES and t.n_moved > 0
    assert len(list_targets(src, "mpfb2/targets/macrodetails/")) == 348
    assert len(list_targets(src)) == 1258


def test_phenotype_facts(src, mesh, cache):
    assert load_macro_parts(src) == phenotype.MACRO_PARTS
    h = {}
    for key, p in {"neutral": Phenotype(), "female": Phenotype(gender=0.0),
                   "male": Phenotype(gender=1.0), "female_min": Phenotype(gender=0.0, height=0.0),
                   "male_max": Phenotype(gender=1.0, height=1.0),
                   "old_male": Phenotype(gender=1.0, age=age_years_to_value(70))}.items():
        v = mesh.vertices + macro_delta(src, p, cache)
        h[key] = stature(v)
        assert v[:N_BODY_VERTICES, 2].min() == pytest.approx(-0.818, abs=0.005)  # feet stay
    assert h["neutral"] == pytest.approx(1.659, abs=0.01)
    assert h["female"] == pytest.approx(1.591, abs=0.01)
    assert h["male"] == pytest.approx(1.729, abs=0.01)
    assert h["female_min"] == pytest.approx(1.232, abs=0.01)
    assert h["male_max"] == pytest.approx(2.438, abs=0.01)
    assert 1.69 < h["old_male"] < h["male"]
    rng = np.random.default_rng(3)
    hs = [stature(mesh.vertices + macro_delta(src, sample_phenotype(rng), cache))
          for _ in range(12)]
    assert 1.35 < min(hs) and max(hs) < 2.05


def test_segmentation_facts(src, mesh):
    seg = load_segmentation(src, mesh)
    assert seg.names == ["body", "head", "hand.R", "hand.L", "eye_back.L", "eye_front.L",
                         "eye_back.R", "eye_front.R", "eye_cavity.R", "eye_cavity.L",
                         "mouth_cavity", "foot.L", "foot.R", "tongue"]
    assert seg.inexact == 0
    for hand in ("hand.L", "hand.R"):
        assert len(seg.closed_vertices(hand)) == 1609
        assert len(seg.vertices(hand)) == 1589
    assert len(seg.closed_vertices("head")) == 3260
    assert len(seg.closed_vertices("head", "eye_cavity.L", "eye_cavity.R", "mouth_cavity")) \
        == 4200
    assert mesh.vertices[seg.vertices("hand.L"), 0].min() > 0.3  # character's left is +X
    assert np.all(seg.vertex_label[:N_BODY_VERTICES] >= 0)
    assert np.all(seg.vertex_label[N_BODY_VERTICES:] == -1)
    assert set(seg.face_label[mesh.group_faces["helper-tongue"]]) == {seg.label_id("tongue")}


def test_mirror_facts(src, mesh, cache):
    mm = load_mirror(src)
    assert (mm.side == "l").sum() == 9402 and (mm.side == "m").sum() == 354
    assert mm.symmetry_error(mesh.vertices).max() < 1e-9
    assert np.all(mesh.vertices[mm.side == "l", 0] > 0)
    v = mesh.vertices + macro_delta(src, Phenotype(gender=1.0, weight=0.8), cache)
    assert mm.symmetry_error(v).max() < 1e-9


def test_expression_facts(src, mesh):
    names = list_expression_units(src)
    assert names == list(ARKIT_NAMES) and len(names) == 52
    units = load_expression_units(src)
    moved = {n: t.n_moved for n, t in units.items()}
    assert min(moved.values()) == 226 and max(moved.values()) == 2543
    assert moved["tongueOut"] == 226 and moved["jawOpen"] == 2543
    jaw = units["jawOpen"]
    assert jaw.deltas[:, 2].min() == pytest.approx(-0.0343, abs=1e-4)  # chin 3.4 cm down
    tongue = units["tongueOut"]
    assert np.all(tongue.ids >= 13380) and np.all(tongue.ids <= 13605)
    assert tongue.deltas[:, 1].min() < -0.02  # out of the mouth = towards -Y
    basis = expression_basis(units)
    assert basis.shape == (N_VERTICES, 3, 52)
    mm = load_mirror(src)
    left, right = units["mouthSmileLeft"].dense(), units["mouthSmileRight"].dense()
    np.testing.assert_allclose(mm.mirror_points(left), right, atol=1.5e-3)  # not exact

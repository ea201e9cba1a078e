"""Point cloud files (PLY, PCD, XYZ), LZF, clouds and depth back-projection."""
from __future__ import annotations

import struct

import numpy as np
import pytest

from totalcapture.io.lzf import LZFError, lzf_compress, lzf_decompress
from totalcapture.io.point_cloud import PointCloudWarning, read_point_cloud, write_point_cloud
from totalcapture.pointcloud import PointCloud, backproject_depth, merge_clouds
from totalcapture.studio.rig import intrinsics, look_at


def random_cloud(n: int = 50, seed: int = 0, centre=(0.5, -2.0, 1.5)) -> PointCloud:
    rng = np.random.default_rng(seed)
    return PointCloud(rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), rng.integers(0, 256, (n, 3)),
                      np.array(centre, dtype=float), labels=rng.integers(0, 7, n))


# ---- round trips ---------------------------------------------------------------------------

@pytest.mark.parametrize("name,kw,tol", [
    ("c.ply", {"binary": True}, 0.0), ("c.ply", {"binary": False}, 0.0),
    ("c.pcd", {"binary": True}, 1e-6), ("c.pcd", {"binary": False}, 1e-6),
    ("c.pcd", {"pcd_data": "binary_compressed"}, 1e-6),
])
def test_round_trip_keeps_everything(tmp_path, name, kw, tol):
    c = random_cloud()
    path = tmp_path / name
    write_point_cloud(path, c, **kw)
    r = read_point_cloud(path)
    assert len(r) == len(c)
    np.testing.assert_allclose(r.points, c.points, atol=tol * 10, rtol=tol)
    np.testing.assert_allclose(r.normals, c.normals, atol=tol * 10, rtol=tol)
    np.testing.assert_array_equal(r.colours, c.colours)
    np.testing.assert_array_equal(r.labels, c.labels)
    np.testing.assert_allclose(r.sensor_centre, c.sensor_centre)
    assert r.meta["invalid_points"] == 0
    assert not list(tmp_path.glob("*.tmp"))          # the atomic write left nothing behind


def test_xyz_round_trip_and_column_layouts(tmp_path):
    c = random_cloud()
    write_point_cloud(tmp_path / "c.xyz", c)
    r = read_point_cloud(tmp_path / "c.xyz")
    np.testing.assert_allclose(r.points, c.points, rtol=0, atol=0)
    np.testing.assert_allclose(r.normals, c.normals)
    np.testing.assert_array_equal(r.colours, c.colours)
    (tmp_path / "p.xyz").write_text("# comment\n1 2 3\n\n4 5 6\n")
    r = read_point_cloud(tmp_path / "p.xyz")
    np.testing.assert_array_equal(r.points, [[1, 2, 3], [4, 5, 6]])
    assert r.normals is None and r.colours is None
    (tmp_path / "rgb.xyz").write_text("1 2 3 255 0 10\n4 5 6 0 128 0\n")
    r = read_point_cloud(tmp_path / "rgb.xyz")
    assert r.normals is None
    np.testing.assert_array_equal(r.colours, [[255, 0, 10], [0, 128, 0]])
    (tmp_path / "n.xyz").write_text("1 2 3 0 0 1\n4 5 6 0.6 0.8 0\n")
    r = read_point_cloud(tmp_path / "n.xyz")
    assert r.colours is None
    np.testing.assert_allclose(r.normals, [[0, 0, 1], [0.6, 0.8, 0]])
    # An explicit layout wins over the guess.
    r = read_point_cloud(tmp_path / "rgb.xyz", xyz_columns="xyzn")
    np.testing.assert_allclose(r.normals[0], [255, 0, 10])


# ---- files written by hand in each format --------------------------------------------------

def test_reads_hand_written_ascii_ply_with_faces(tmp_path):
    text = ("ply\nformat ascii 1.0\ncomment made by hand\nelement vertex 3\nproperty float x\nproperty float y\n"
            "property float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n"
            "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
            "0 0 0 255 0 0\n1 0 0 0 255 0\n0 1 0.5 0 0 255\n3 0 1 2\n")
    (tmp_path / "t.ply").write_text(text)
    r = read_point_cloud(tmp_path / "t.ply")
    np.testing.assert_allclose(r.points, [[0, 0, 0], [1, 0, 0], [0, 1, 0.5]])
    np.testing.assert_array_equal(r.colours, [[255, 0, 0], [0, 255, 0], [0, 0, 255]])
    assert r.normals is None and r.sensor_centre is None


def test_reads_big_endian_ply_after_a_list_element(tmp_path):
    """A face element (variable-length rows) before the vertices must be walked past."""
    head = ("ply\nformat binary_big_endian 1.0\nelement face 2\nproperty list uchar int vertex_indices\n"
            "element vertex 2\nproperty double x\nproperty double y\nproperty double z\nproperty float nx\n"
            "property float ny\nproperty float nz\nend_header\n").encode()
    faces = struct.pack(">B3i", 3, 0, 1, 1) + struct.pack(">B4i", 4, 1, 0, 1, 0)
    verts = struct.pack(">3d3f", 1.5, -2.0, 3.25, 0, 0, 1) + struct.pack(">3d3f", 0.1, 0.2, 0.3, 1, 0, 0)
    (tmp_path / "b.ply").write_bytes(head + faces + verts)
    r = read_point_cloud(tmp_path / "b.ply")
    np.testing.assert_allclose(r.points, [[1.5, -2.0, 3.25], [0.1, 0.2, 0.3]])
    np.testing.assert_allclose(r.normals, [[0, 0, 1], [1, 0, 0]])


PCD_ASCII = """# .PCD v0.7 - Point Cloud Data file format
VERSION 0.7
FIELDS x y z rgb
SIZE 4 4 4 4
TYPE F F F F
COUNT 1 1 1 1
WIDTH 3
HEIGHT 1
VIEWPOINT 0.5 1.0 2.0 1 0 0 0
POINTS 3
DATA ascii
0.93773 0.33763 0 {c0}
0.90805 0.35641 0 {c1}
-0.1 2.5 1 {c2}
"""


def packed_rgb_float(r: int, g: int, b: int) -> float:
    """PCL's rgb: the bits 0x00RRGGBB stored in a float32."""
    return struct.unpack("<f", struct.pack("<I", (r << 16) | (g << 8) | b))[0]


def test_reads_hand_written_ascii_pcd_with_viewpoint_and_packed_rgb(tmp_path):
    cols = [(255, 0, 0), (0, 255, 0), (10, 20, 30)]
    text = PCD_ASCII.format(**{f"c{i}": repr(packed_rgb_float(*c)) for i, c in enumerate(cols)})
    (tmp_path / "a.pcd").write_text(text)
    r = read_point_cloud(tmp_path / "a.pcd")
    np.testing.assert_allclose(r.points, [[0.93773, 0.33763, 0], [0.90805, 0.35641, 0], [-0.1, 2.5, 1]], rtol=1e-6)
    np.testing.assert_array_equal(r.colours, cols)
    np.testing.assert_allclose(r.sensor_centre, [0.5, 1.0, 2.0])
    # The caller's sensor centre wins.
    r = read_point_cloud(tmp_path / "a.pcd", sensor_centre=[9, 8, 7])
    np.testing.assert_allclose(r.sensor_centre, [9, 8, 7])


def _pcd_header(fields, sizes, types, counts, n, data, width=None, height=1):
    width = n if width is None else width
    return ("VERSION 0.7\nFIELDS " + " ".join(fields) + "\nSIZE " + " ".join(map(str, sizes)) + "\nTYPE "
            + " ".join(types) + "\nCOUNT " + " ".join(map(str, counts)) + f"\nWIDTH {width}\nHEIGHT {height}\n"
            f"VIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {data}\n").encode()


def test_reads_binary_pcd_with_padding_and_count_fields(tmp_path):
    """Packed records with a double field, a 3-wide histogram, padding and a uint8 label."""
    rec = np.dtype([("x", "<f8"), ("y", "<f8"), ("z", "<f8"), ("h", "<f4", (3,)), ("_", "u1", (2,)),
                    ("label", "<u2")])
    a = np.zeros(4, rec)
    a["x"], a["y"], a["z"] = [1, 2, 3, 4], [0.5, 0.25, 0, -1], [9, 8, 7, 6]
    a["label"] = [1, 2, 3, 4]
    head = _pcd_header(["x", "y", "z", "h", "_", "label"], [8, 8, 8, 4, 1, 2], ["F", "F", "F", "F", "U", "U"],
                       [1, 1, 1, 3, 2, 1], 4, "binary")
    (tmp_path / "b.pcd").write_bytes(head + a.tobytes())
    r = read_point_cloud(tmp_path / "b.pcd")
    np.testing.assert_array_equal(r.points, np.stack([a["x"], a["y"], a["z"]], 1))
    np.testing.assert_array_equal(r.labels, [1, 2, 3, 4])


def test_reads_binary_compressed_pcd_column_layout(tmp_path):
    """binary_compressed stores each field's column in turn (not records); build it by hand."""
    n = 5
    xyz = np.arange(3 * n, dtype="<f4").reshape(n, 3) / 4
    normals = np.tile(np.array([0, 0, 1], dtype="<f4"), (n, 1))
    raw = b"".join(np.ascontiguousarray(col).tobytes() for col in
                   (xyz[:, 0], xyz[:, 1], xyz[:, 2], normals[:, 0], normals[:, 1], normals[:, 2]))
    packed = lzf_compress(raw)
    head = _pcd_header(["x", "y", "z", "normal_x", "normal_y", "normal_z"], [4] * 6, ["F"] * 6, [1] * 6, n,
                       "binary_compressed")
    (tmp_path / "c.pcd").write_bytes(head + struct.pack("<II", len(packed), len(raw)) + packed)
    r = read_point_cloud(tmp_path / "c.pcd")
    np.testing.assert_array_equal(r.points, xyz)
    np.testing.assert_array_equal(r.normals, normals)


def test_organised_pcd_nan_points_are_reported_and_dropped(tmp_path):
    pts = np.array([[0, 0, 1], [np.nan, np.nan, np.nan], [1, 1, 1], [np.nan, 0, 0]], dtype="<f4")
    head = _pcd_header(["x", "y", "z"], [4, 4, 4], ["F", "F", "F"], [1, 1, 1], 4, "binary", width=2, height=2)
    (tmp_path / "o.pcd").write_bytes(head + pts.tobytes())
    with pytest.warns(PointCloudWarning, match="2 of 4 points are NaN"):
        r = read_point_cloud(tmp_path / "o.pcd")
    assert len(r) == 2 and r.meta["invalid_points"] == 2 and r.meta["organised"] == (2, 2)
    with pytest.warns(PointCloudWarning, match="kept"):
        r = read_point_cloud(tmp_path / "o.pcd", drop_invalid=False)
    assert len(r) == 4 and r.finite.sum() == 2


def test_empty_cloud_is_reported_not_a_crash(tmp_path):
    write_point_cloud(tmp_path / "e.ply", PointCloud(np.zeros((0, 3))))
    with pytest.warns(PointCloudWarning, match="no points"):
        r = read_point_cloud(tmp_path / "e.ply")
    assert len(r) == 0 and r.points.shape == (0, 3)
    (tmp_path / "e.xyz").write_text("# nothing\n")
    with pytest.warns(PointCloudWarning, match="no points"):
        assert len(read_point_cloud(tmp_path / "e.xyz")) == 0


# ---- malformed files name the file and the field -------------------------------------------

PLY_OK = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n"


@pytest.mark.parametrize("text,field", [
    (PLY_OK.replace("format ascii 1.0\n", ""), "format"),
    (PLY_OK.replace("ascii", "binary_middle_endian"), "format"),
    (PLY_OK.replace("property float y", "property quaternion y"), "property y"),
    (PLY_OK.replace("property float z\n", ""), "property z"),
    (PLY_OK.replace("element vertex 1", "element vertex lots"), "element"),
    (PLY_OK.replace("1 2 3\n", "1 2\n"), "element vertex"),
    (PLY_OK.replace("element vertex 1", "element vertex 2"), "element vertex"),
    (PLY_OK.replace("end_header", "end_hdr"), "header"),
    (PLY_OK + "", None),
])
def test_malformed_ply_names_the_field(tmp_path, text, field):
    path = tmp_path / "bad.ply"
    path.write_text(text)
    if field is None:
        assert len(read_point_cloud(path)) == 1
        return
    with pytest.raises(ValueError) as e:
        read_point_cloud(path)
    assert str(path) in str(e.value) and field in str(e.value)


def test_truncated_binary_ply_names_the_element(tmp_path):
    write_point_cloud(tmp_path / "t.ply", random_cloud(10))
    data = (tmp_path / "t.ply").read_bytes()
    (tmp_path / "t.ply").write_bytes(data[:-20])
    with pytest.raises(ValueError, match=r"element vertex: file ends after 9 of 10 rows"):
        read_point_cloud(tmp_path / "t.ply")


PCD_OK = ("VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 1\nHEIGHT 1\n"
          "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 1\nDATA ascii\n1 2 3\n")


@pytest.mark.parametrize("text,field", [
    (PCD_OK.replace("FIELDS x y z\n", ""), "FIELDS"),
    (PCD_OK.replace("SIZE 4 4 4", "SIZE 4 4"), "SIZE"),
    (PCD_OK.replace("TYPE F F F", "TYPE F F Q"), "TYPE"),
    (PCD_OK.replace("FIELDS x y z", "FIELDS x y w"), "field z"),
    (PCD_OK.replace("POINTS 1", "POINTS 2"), "POINTS"),
    (PCD_OK.replace("DATA ascii", "DATA zipped"), "DATA"),
    (PCD_OK.replace("VIEWPOINT 0 0 0 1 0 0 0", "VIEWPOINT 0 0 0"), "VIEWPOINT"),
    (PCD_OK.replace("WIDTH 1", "WIDTH one"), "WIDTH"),
    (PCD_OK.replace("1 2 3\n", "1 2\n"), "DATA ascii"),
    (PCD_OK.replace("VERSION 0.7", "COLOUR 0.7"), "COLOUR"),
])
def test_malformed_pcd_names_the_field(tmp_path, text, field):
    path = tmp_path / "bad.pcd"
    path.write_text(text)
    with pytest.raises(ValueError) as e:
        read_point_cloud(path)
    assert str(path) in str(e.value) and field in str(e.value)


def test_truncated_binary_and_corrupt_compressed_pcd(tmp_path):
    c = random_cloud(20)
    write_point_cloud(tmp_path / "b.pcd", c)
    data = (tmp_path / "b.pcd").read_bytes()
    (tmp_path / "b.pcd").write_bytes(data[:-5])
    with pytest.raises(ValueError, match="DATA binary"):
        read_point_cloud(tmp_path / "b.pcd")
    write_point_cloud(tmp_path / "z.pcd", c, pcd_data="binary_compressed")
    data = bytearray((tmp_path / "z.pcd").read_bytes())
    start = data.index(b"DATA binary_compressed\n") + len(b"DATA binary_compressed\n")
    struct.pack_into("<I", data, start + 4, 7)           # a wrong uncompressed size
    (tmp_path / "z.pcd").write_bytes(bytes(data))
    with pytest.raises(ValueError, match="binary_compressed: uncompressed size 7"):
        read_point_cloud(tmp_path / "z.pcd")


def test_malformed_xyz_and_unknown_extension(tmp_path):
    (tmp_path / "a.xyz").write_text("1 2 3\n4 5\n")
    with pytest.raises(ValueError, match=r"a.xyz: line 2: 2 columns"):
        read_point_cloud(tmp_path / "a.xyz")
    (tmp_path / "b.xyz").write_text("1 2 3 4\n")
    with pytest.raises(ValueError, match=r"line 1: 4 columns"):
        read_point_cloud(tmp_path / "b.xyz")
    (tmp_path / "c.xyz").write_text("1 2 3\n4 five 6\n")
    with pytest.raises(ValueError, match=r"line 2: not a number"):
        read_point_cloud(tmp_path / "c.xyz")
    with pytest.raises(ValueError, match="format"):
        read_point_cloud(tmp_path / "d.obj")


# ---- LZF ---------------------------------------------------------------------------------

def test_lzf_known_stream_and_round_trips():
    # Literal "abc" (control 2), then a back reference of length 6 at distance 3: (6-2)<<5, 3-1.
    assert lzf_decompress(bytes([2]) + b"abc" + bytes([0x80, 2]), 9) == b"abcabcabc"
    # A long reference uses the extra length byte: 7<<5 then 40-2-7 = 31.
    assert lzf_decompress(bytes([0]) + b"z" + bytes([0xE0, 31, 0]), 41) == b"z" * 41
    rng = np.random.default_rng(3)
    for data in (b"", b"q", b"abcd" * 500, bytes(rng.integers(0, 3, 20000, dtype=np.uint8)),
                 np.linspace(0, 1, 5000).astype("<f4").tobytes()):
        packed = lzf_compress(data)
        assert lzf_decompress(packed, len(data)) == data
    assert len(lzf_compress(b"abcd" * 500)) < 100
    with pytest.raises(LZFError, match="before the start"):
        lzf_decompress(bytes([0x80, 5]), 6)
    with pytest.raises(LZFError, match="header says"):
        lzf_decompress(bytes([2]) + b"abc", 4)


# ---- clouds --------------------------------------------------------------------------------

def test_merge_keeps_each_sensor_centre_and_writes_them(tmp_path):
    a, b = random_cloud(5, 1, (1, 0, 0)), random_cloud(7, 2, (0, 1, 0))
    m = merge_clouds([a, b])
    assert len(m) == 12 and m.sensor_centre.shape == (2, 3)
    np.testing.assert_array_equal(m.sensor_index, [0] * 5 + [1] * 7)
    np.testing.assert_allclose(m.point_sensor_centres()[6], [0, 1, 0])
    for name in ("m.ply", "m.pcd"):
        write_point_cloud(tmp_path / name, m)
        r = read_point_cloud(tmp_path / name)
        np.testing.assert_allclose(r.sensor_centre, m.sensor_centre)
        np.testing.assert_array_equal(r.sensor_index, m.sensor_index)
    with pytest.raises(ValueError, match="sensor_index"):
        PointCloud(np.zeros((2, 3)), sensor_centre=np.zeros((2, 3)))
    with pytest.raises(ValueError, match="normals"):
        PointCloud(np.zeros((2, 3)), normals=np.zeros((3, 3)))


# ---- depth back-projection -----------------------------------------------------------------

def _camera(dist=()):
    return look_at("d", (0.3, -2.5, 1.2), (0.0, 0.0, 1.0), intrinsics((64, 48), 50.0), (64, 48), dist)


def test_backprojection_recovers_known_points():
    cam = _camera()
    rng = np.random.default_rng(0)
    h, w = 48, 64
    flat = np.sort(rng.choice(h * w, 30, replace=False))    # row-major, the cloud's order
    u, v = flat % w, flat // w
    z_mm = rng.integers(800, 4000, 30)
    # The world point of pixel (u, v) at depth z, from K, R, t written out by hand.
    z = z_mm / 1000.0
    x_cam = np.stack([(u - cam.K[0, 2]) / cam.K[0, 0] * z, (v - cam.K[1, 2]) / cam.K[1, 1] * z, z], 1)
    truth = (cam.R.T @ (x_cam - cam.t).T).T
    depth_mm = np.zeros((h, w), dtype=np.uint16)
    depth_mm[v, u] = z_mm
    cloud = backproject_depth(depth_mm, cam, depth_scale=0.001)
    assert len(cloud) == 30
    np.testing.assert_array_equal(cloud.meta["pixels"], np.stack([u, v], 1))
    np.testing.assert_allclose(cloud.points, truth, atol=1e-12)
    np.testing.assert_allclose(cloud.sensor_centre, cam.centre)
    assert cloud.meta["holes"] == h * w - 30
    # Limits of the working range drop points but are not holes.
    near = backproject_depth(depth_mm, cam, depth_scale=0.001, max_depth_m=2.0)
    assert len(near) == int((z <= 2.0).sum()) and near.meta["out_of_range"] == int((z > 2.0).sum())


def test_backprojection_undoes_distortion_and_skips_holes():
    cam = _camera(dist=(-0.25, 0.08, 0.001, -0.002, 0.0))
    h, w = 48, 64
    rng = np.random.default_rng(1)
    depth = rng.uniform(1.0, 3.0, (h, w))
    depth[5, :] = 0.0
    depth[7, 3] = np.nan
    labels = rng.integers(0, 5, (h, w))
    cloud = backproject_depth(depth, cam, labels=labels)
    assert len(cloud) == h * w - w - 1 and cloud.meta["holes"] == w + 1
    # Project with OpenCV's own distortion model: every point lands on its pixel centre.
    uv = cam.project(cloud.points)
    np.testing.assert_allclose(uv, cloud.meta["pixels"], atol=1e-4)
    z = cam.to_camera(cloud.points)[:, 2]
    px = cloud.meta["pixels"]
    np.testing.assert_allclose(z, depth[px[:, 1], px[:, 0]], rtol=1e-12)
    np.testing.assert_array_equal(cloud.labels, labels[px[:, 1], px[:, 0]])
    # Range images (distance along the ray) land on the same points.
    rng_img = np.linalg.norm(cam.to_camera(cloud.points), axis=1)
    full = np.zeros((h, w))
    full[px[:, 1], px[:, 0]] = rng_img
    again = backproject_depth(full, cam, depth_is_range=True)
    np.testing.assert_allclose(again.points, cloud.points, atol=1e-9)


def test_backprojection_rejects_wrong_shapes():
    cam = _camera()
    with pytest.raises(ValueError, match=r"depth: expected shape \(48, 64\)"):
        backproject_depth(np.zeros((64, 48)), cam)
    with pytest.raises(ValueError, match="depth_scale"):
        backproject_depth(np.zeros((48, 64)), cam, depth_scale=0)
    with pytest.raises(ValueError, match="colour"):
        backproject_depth(np.ones((48, 64)), cam, colour=np.zeros((48, 64)))

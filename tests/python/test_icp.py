"""ICP after the keypoint fit (fit_frame with a cloud), on a synthetic studio capture of a person
the model cannot fit exactly (shape outside the basis, clothes): it pulls the surface onto the
data, clutter and floor do not pull it, and bad clouds leave the keypoint fit with a warning."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from totalcapture.fitting import FitOptions, IcpOptions, fit_frame
from totalcapture.pointcloud.cloud import PointCloud

ALL = ["body25", "hand21_left", "hand21_right", "face70"]
SIGMA = {"body25": 0.01, "face70": 0.002}


@pytest.fixture(scope="module")
def capture(frank, ctx):
    from totalcapture.studio.capture import CaptureOptions, Studio
    from totalcapture.studio.ground_truth import make_person
    person = make_person(frank, ctx, 2)
    studio = Studio.default(n_colour=4, colour_scale=0.25, depth_scale=0.5)
    cap = studio.capture(person, 2, CaptureOptions(colour_images=False, depth_colour=False))
    rng = np.random.default_rng(7)
    kp = {}
    for c in ALL:
        x = person.keypoints[c]
        kp[c] = np.concatenate([x + rng.normal(scale=SIGMA.get(c, 0.005), size=x.shape), np.ones((len(x), 1))], axis=1)
    return person, cap, kp


def _person_cloud(cloud: PointCloud) -> PointCloud:
    from totalcapture.studio.scene import is_person
    keep = is_person(cloud.labels)
    return PointCloud(points=cloud.points[keep], sensor_centre=cloud.sensor_centre,
                      sensor_index=cloud.sensor_index[keep], source="person only")


def _data_distance(vertices: np.ndarray, frank, cloud: PointCloud) -> float:
    """Mean distance from the person's cloud points to the fitted surface (dense surface samples)."""
    import trimesh
    mesh = trimesh.Trimesh(vertices, frank.faces, process=False)
    samples, _ = trimesh.sample.sample_surface(mesh, 200_000, seed=0)
    d, _ = cKDTree(samples).query(cloud.points[::7])
    return float(np.mean(d))


def test_icp_pulls_the_surface_onto_the_data(frank, capture):
    person, cap, kp = capture
    base = fit_frame(frank, kp)
    fit = fit_frame(frank, kp, cloud=cap.merged)
    assert fit.icp is not None and fit.icp["applied"] and fit.icp["searches"]
    assert all(s["pairs"] > 300 for s in fit.icp["searches"])
    mine = _person_cloud(cap.merged)
    before, after = _data_distance(base.vertices, frank, mine), _data_distance(fit.vertices, frank, mine)
    assert after < 0.85 * before                      # closer to what the sensors saw
    assert fit.icp["searches"][-1]["mean_distance_m"] < 0.006
    # Keypoints still hold: the body keypoints move by less than their noise.
    assert np.nanmean(np.linalg.norm(fit.keypoints["body25"] - person.keypoints["body25"], axis=1)) < 0.02
    assert any(k.startswith("icp_") for k in fit.term_costs)


def test_a_warm_start_keeps_its_temporal_pull_through_icp(frank, capture):
    """Tracking with a cloud: the ICP stage keeps the warm start's pull to the previous frame
    (a pull far stiffer than any motion holds the poses there), a cold fit has none."""
    person, cap, kp = capture
    previous = fit_frame(frank, kp).params
    stiff = FitOptions(warm_start=True, temporal_pose_sigma_rad=1e-5, temporal_expression_sigma=1e-5)
    fit = fit_frame(frank, kp, stiff, initial=previous, cloud=cap.merged)
    assert fit.icp is not None and fit.icp["applied"]
    assert "temporal_body_pose" in fit.term_costs and "temporal_expression" in fit.term_costs
    for name in ("body_pose", "face_pose", "expression"):
        assert np.abs(fit.block(frank, name) - previous[frank.block(name)]).max() < 1e-3, name
    cold = fit_frame(frank, kp, cloud=cap.merged)
    assert not any(k.startswith("temporal_") for k in cold.term_costs)


def test_floor_and_clutter_do_not_pull_the_fit(frank, capture):
    """The issue's check: with the floor and clutter points vs without them (the person's points and
    the sensor's flying pixels at the person's edges stay: they are the person's data)."""
    from totalcapture.studio.scene import Label
    _, cap, kp = capture
    m = cap.merged
    keep = ~np.isin(m.labels, [int(Label.FLOOR), int(Label.CLUTTER)])
    without = PointCloud(points=m.points[keep], sensor_centre=m.sensor_centre, sensor_index=m.sensor_index[keep])
    with_clutter = fit_frame(frank, kp, cloud=m)
    clean = fit_frame(frank, kp, cloud=without)
    assert with_clutter.icp["points_used"] < len(m.points)          # cropped, and the floor plane dropped
    # Reverse pairs (cloud -> model) are on by default; their points are picked voxel by voxel,
    # so the person's points are the same ones with or without the clutter.
    assert all(s["reverse_pairs"] > 100 for s in with_clutter.icp["searches"])
    assert np.linalg.norm(with_clutter.vertices - clean.vertices, axis=1).mean() < 0.002


def test_bad_clouds_leave_the_keypoint_fit_with_a_warning(frank, capture):
    _, cap, kp = capture
    base = fit_frame(frank, kp)
    cases = {
        "empty": (np.zeros((0, 3)), "no usable points"),
        "nan": (np.full((500, 3), np.nan), "no usable points"),
        "millimetres": (cap.merged.points[::50] * 1000.0, "millimetres"),
        "far away": (cap.merged.points[::50] + [30.0, 0.0, 0.0], "ICP skipped"),
    }
    for name, (pts, message) in cases.items():
        r = fit_frame(frank, kp, cloud=pts)
        assert r.icp is None, name
        assert any(message in w for w in r.warnings), (name, r.warnings)
        assert np.allclose(r.params, base.params), name        # deterministic keypoint fit, untouched
    # Some NaN points among good ones: dropped, reported, ICP still runs.
    pts = cap.merged.points.copy()
    pts[::10] = np.nan
    cloud = PointCloud(points=pts, sensor_centre=cap.merged.sensor_centre, sensor_index=cap.merged.sensor_index)
    r = fit_frame(frank, kp, cloud=cloud)
    assert r.icp["applied"] and any("NaN" in w for w in r.warnings)


def test_huge_clouds_are_subsampled_with_a_warning(frank, capture):
    _, cap, kp = capture
    r = fit_frame(frank, kp, FitOptions(icp=IcpOptions(max_cloud_points=20_000, searches=2)), cloud=cap.merged)
    assert r.icp["applied"]
    assert any("subsampled" in w for w in r.warnings)


def test_icp_options_are_checked(frank, capture):
    _, cap, kp = capture
    with pytest.raises(ValueError, match="searches"):
        fit_frame(frank, kp, FitOptions(icp=IcpOptions(searches=0)), cloud=cap.merged)
    with pytest.raises(ValueError, match="reverse_voxel_m"):
        fit_frame(frank, kp, FitOptions(icp=IcpOptions(reverse_voxel_m=0.0)), cloud=cap.merged)
    with pytest.raises(ValueError, match="plane_distance_m"):
        fit_frame(frank, kp, FitOptions(icp=IcpOptions(plane_distance_m=-0.01)), cloud=cap.merged)
    with pytest.raises(ValueError, match="end_distance_m"):
        fit_frame(frank, kp, FitOptions(icp=IcpOptions(start_distance_m=0.01, end_distance_m=0.05)), cloud=cap.merged)


def test_cli_and_cpp_binary_agree_with_a_cloud(frank, capture, tmp_path):
    """The same frame file and PLY cloud give the same fit from `totalcapture fit --cloud` and the
    C++ fit_frame binary (the cloud's preparation lives in the core, shared by both)."""
    import json
    import shutil
    import subprocess
    import sys
    from pathlib import Path
    from totalcapture.io.frame_file import write_frame
    from totalcapture.io.point_cloud import write_point_cloud
    _, cap, kp = capture
    frame, ply = tmp_path / "f.json", tmp_path / "c.ply"
    write_frame(frame, kp)
    sub = cap.merged.subset(np.arange(0, len(cap.merged.points), 4)) if hasattr(cap.merged, "subset") else cap.merged
    write_point_cloud(ply, sub)
    py_out, cpp_out = tmp_path / "py.json", tmp_path / "cpp.json"
    subprocess.run([sys.executable, "-m", "totalcapture.cli", "fit", "--frame", str(frame), "--cloud", str(ply),
                    "--out", str(py_out), "--model", frank.metadata["path"]], check=True, capture_output=True)
    a = json.loads(py_out.read_text())
    assert a["icp"]["applied"] and a["icp"]["searches"]
    binary = shutil.which("fit_frame") or next(iter(Path(__file__).resolve().parents[2].glob("build/*/fit_frame")), None)
    if binary is None:
        pytest.skip("the C++ fit_frame binary is not built (cmake --build build)")
    subprocess.run([str(binary), "--model", frank.metadata["path"], "--frame", str(frame), "--cloud", str(ply),
                    "--out", str(cpp_out)], check=True, capture_output=True)
    b = json.loads(cpp_out.read_text())
    assert b["icp"]["applied"]
    for block in a["parameters"]:
        np.testing.assert_allclose(a["parameters"][block], b["parameters"][block], atol=1e-7)


def test_hands_given_on_the_wrong_side_are_settled_before_icp(frank, capture):
    """The hand-side check runs once, before the keypoint fit and ICP alike: swapped hands give
    the fit of the hands given right, with the change in input_changes (not in the cloud's
    warnings)."""
    person, cap, kp = capture
    swapped = dict(kp)
    swapped["hand21_left"], swapped["hand21_right"] = kp["hand21_right"], kp["hand21_left"]
    right = fit_frame(frank, kp, cloud=cap.merged)
    fixed = fit_frame(frank, swapped, cloud=cap.merged)
    assert right.input_changes == [] and len(fixed.input_changes) == 1 and "swapped" in fixed.input_changes[0]
    assert fixed.icp is not None and fixed.icp["applied"]
    assert not any("swapped" in w for w in fixed.icp["warnings"])
    np.testing.assert_allclose(fixed.params, right.params, atol=1e-9)
    np.testing.assert_array_equal(fixed.keypoints["hand21_left"], right.keypoints["hand21_right"])

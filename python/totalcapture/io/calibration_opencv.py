"""OpenCV FileStorage YAML calibrations (intri.yml + extri.yml, as EasyMocap writes them) -> list[Camera]."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Mapping, Optional

import cv2
import numpy as np

from ..cameras.camera import Camera, cameras_by_name
from ..schemas import validate
from .frame_file import UNIT_SCALE

INTRI_FILE = "intri.yml"
EXTRI_FILE = "extri.yml"
# R_<name> (Rodrigues) and Rot_<name> (3x3) must agree this well when a file has both (radians).
ROTATION_AGREEMENT = 1e-3


class _Storage:
    """A FileStorage opened for reading, whose lookups raise ValueError naming file and field."""

    def __init__(self, path: Path):
        self.path = path
        if not path.is_file():
            raise ValueError(f"{path}: cannot read: no such file")
        try:
            self.fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
        except cv2.error as e:
            raise ValueError(f"{path}: not an OpenCV FileStorage file: {e.err}") from None
        if not self.fs.isOpened():
            raise ValueError(f"{path}: not an OpenCV FileStorage file")
        validate(self.layout(), "opencv_calibration", str(path))

    def layout(self) -> dict[str, str]:
        """Top-level node -> kind (matrix, sequence, string, number, map), for the schema."""
        out = {}
        root = self.fs.root()
        for key in root.keys():
            node = root.getNode(key)
            if node.isSeq():
                out[key] = "sequence"
            elif node.isString():
                out[key] = "string"
            elif node.isInt() or node.isReal():
                out[key] = "number"
            elif node.isMap():
                out[key] = "matrix" if node.mat() is not None else "map"
            else:
                out[key] = "none"
        return out

    def has(self, key: str) -> bool:
        node = self.fs.getNode(key)
        return not (node.empty() or node.isNone())

    def names(self, key: str) -> list[str]:
        node = self.fs.getNode(key)
        if not node.isSeq() or node.size() == 0:
            raise ValueError(f"{self.path}: {key}: expected a non-empty list of camera names")
        out = []
        for i in range(node.size()):
            item = node.at(i)
            if item.isString():
                out.append(item.string())
            elif item.isInt() or item.isReal():  # EasyMocap names like 01 may come back as numbers
                out.append(str(int(item.real())))
            else:
                raise ValueError(f"{self.path}: {key}[{i}]: expected a camera name")
        return out

    def matrix(self, key: str, shapes: tuple[tuple[int, int], ...], what: str) -> np.ndarray:
        node = self.fs.getNode(key)
        mat = None if node.empty() or node.isNone() else node.mat()
        if mat is None:
            raise ValueError(f"{self.path}: {key}: missing (expected an !!opencv-matrix, {what})")
        if mat.shape not in shapes:
            raise ValueError(f"{self.path}: {key}: expected {what}, got a {mat.shape[0]}x{mat.shape[1]} matrix")
        mat = mat.astype(np.float64)
        if not np.isfinite(mat).all():
            raise ValueError(f"{self.path}: {key}: not finite")
        return mat

    def integer(self, key: str) -> int:
        node = self.fs.getNode(key)
        if not (node.isInt() or node.isReal()) or node.real() != int(node.real()) or node.real() <= 0:
            raise ValueError(f"{self.path}: {key}: expected a positive integer")
        return int(node.real())


def _paths(path: Path, extri: Optional[str | os.PathLike]) -> tuple[Path, Path]:
    if path.is_dir():
        intri_path = path / INTRI_FILE
        extri_path = Path(extri) if extri is not None else path / EXTRI_FILE
    elif extri is not None:
        intri_path, extri_path = path, Path(extri)
    elif path.name.startswith("extri"):
        intri_path, extri_path = path.with_name(path.name.replace("extri", "intri", 1)), path
    else:
        intri_path, extri_path = path, path.with_name(path.name.replace("intri", "extri", 1))
        if extri_path == intri_path:
            extri_path = path.with_name(EXTRI_FILE)
    return intri_path, extri_path


def read_opencv_calibration(path: str | os.PathLike, extri: Optional[str | os.PathLike] = None,
                            image_size: Optional[Mapping[str, tuple[int, int]] | tuple[int, int]] = None,
                            units: str = "metre") -> list[Camera]:
    """Cameras of an intri.yml / extri.yml pair, in the order of intri's `names`.

    `path` is the folder holding both, or the intri file (the extri file is its sibling with
    "intri" replaced by "extri", or `extri`). Assumes EasyMocap's layout: intri has `names` and
    per camera `K_<name>` (3x3) and `dist_<name>` (or `D_<name>`, 1xN or Nx1, OpenCV order), and
    optionally `H_<name>`, `W_<name>` (image size); extri has `R_<name>` (Rodrigues 3x1) and/or
    `Rot_<name>` (3x3) and `T_<name>` (3x1), world to camera, T in `units` (EasyMocap: metres).
    When both rotations are present they must agree (R_ is used). The image size comes from
    H_/W_, else from `image_size` (one (w, h) for all, or per camera name), else it is taken as
    twice the principal point, and meta["size_from"] says which.
    """
    if units not in UNIT_SCALE:
        raise ValueError(f"units: expected one of {', '.join(UNIT_SCALE)}, got {units!r}")
    intri_path, extri_path = _paths(Path(path), extri)
    intri, extr = _Storage(intri_path), _Storage(extri_path)
    names = intri.names("names")
    if extr.has("names"):
        missing = [n for n in names if n not in set(extr.names("names"))]
        if missing:
            raise ValueError(f"{extri_path}: names: no extrinsics for {', '.join(missing)} "
                             f"(listed in {intri_path.name})")
    cameras: list[Camera] = []
    for name in names:
        K = intri.matrix(f"K_{name}", ((3, 3),), "a 3x3 intrinsic matrix")
        dist_key = f"dist_{name}" if intri.has(f"dist_{name}") or not intri.has(f"D_{name}") else f"D_{name}"
        lengths = (4, 5, 8, 12, 14)
        dist = intri.matrix(dist_key, tuple((1, n) for n in lengths) + tuple((n, 1) for n in lengths),
                            "1xN or Nx1 OpenCV distortion coefficients, N in 4, 5, 8, 12, 14").reshape(-1)
        R = _rotation(extr, name)
        t = extr.matrix(f"T_{name}", ((3, 1), (1, 3)), "a 3x1 translation").reshape(3) * UNIT_SCALE[units]
        if intri.has(f"H_{name}") and intri.has(f"W_{name}"):
            size, size_from = (intri.integer(f"W_{name}"), intri.integer(f"H_{name}")), "file"
        elif image_size is not None:
            size = image_size.get(name) if isinstance(image_size, Mapping) else image_size
            if size is None:
                raise ValueError(f"image_size: no size given for camera {name!r} (and {intri_path} has no "
                                 f"H_{name}/W_{name})")
            size_from = "argument"
        else:
            size, size_from = (round(2 * K[0, 2]), round(2 * K[1, 2])), "principal point"
        try:
            cameras.append(Camera(name=name, K=K, dist=dist, R=R, t=t, size=tuple(size),
                                  meta={"size_from": size_from}))
        except ValueError as e:
            raise ValueError(f"{intri_path} + {extri_path.name}: {e}") from None
    cameras_by_name(cameras, str(intri_path))
    return cameras


def _rotation(extr: _Storage, name: str) -> np.ndarray:
    rvec_key, rot_key = f"R_{name}", f"Rot_{name}"
    if not extr.has(rvec_key) and not extr.has(rot_key):
        raise ValueError(f"{extr.path}: {rvec_key}: missing (expected R_{name} (Rodrigues) or Rot_{name} (3x3))")
    R = None
    if extr.has(rvec_key):
        rvec = extr.matrix(rvec_key, ((3, 1), (1, 3)), "a 3x1 Rodrigues vector")
        R, _ = cv2.Rodrigues(rvec.reshape(3, 1))
    if extr.has(rot_key):
        rot = extr.matrix(rot_key, ((3, 3),), "a 3x3 rotation matrix")
        if R is None:
            return rot
        angle = np.linalg.norm(cv2.Rodrigues(rot @ R.T)[0])
        if not angle <= ROTATION_AGREEMENT:
            raise ValueError(f"{extr.path}: {rot_key}: disagrees with {rvec_key} by {angle:.3g} rad")
    return R

"""Draw a fitted mesh and its keypoints over a camera image (OpenCV), for a person to judge a fit."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Mapping, Optional

import cv2
import numpy as np

from ..cameras import Camera, Person2D

MESH_COLOUR = np.array([80, 170, 255], dtype=np.float64)   # BGR, light orange
FITTED_COLOUR = (0, 255, 0)                                  # fitted keypoints, projected
DETECTED_COLOUR = (255, 0, 255)                              # the detector's points


def read_video_frame(path: str | os.PathLike, index: int) -> np.ndarray:
    """Frame `index` (0-based) of a video, or of an image folder, as a BGR image."""
    if Path(path).is_dir():
        return _read_folder_frame(Path(path), index)
    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            raise ValueError(f"{path}: cannot open the video (OpenCV could not read it)")
        cap.set(cv2.CAP_PROP_POS_FRAMES, index)
        ok, image = cap.read()
        if not ok:
            raise ValueError(f"{path}: frame {index} cannot be read (the video has "
                             f"{int(cap.get(cv2.CAP_PROP_FRAME_COUNT))} frames)")
        return image
    finally:
        cap.release()


def _read_folder_frame(folder: Path, index: int) -> np.ndarray:
    from ..tracking.frame_sources import image_files
    files = image_files(folder)
    if not 0 <= index < len(files):
        raise ValueError(f"{folder}: no frame {index} (the folder has {len(files)} images)")
    image = cv2.imread(str(files[index]), cv2.IMREAD_COLOR)
    if image is None:
        raise ValueError(f"{files[index]}: cannot be read as an image")
    return image


def draw_mesh(image: np.ndarray, camera: Camera, vertices: np.ndarray, faces: np.ndarray,
              alpha: float = 0.55) -> np.ndarray:
    """Shaded mesh blended over the image: back faces culled, far triangles painted first."""
    out = image.copy()
    layer = image.copy()
    cam_v = camera.to_camera(vertices)
    uv = camera.project(vertices)
    tri = cam_v[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    centre = tri.mean(axis=1)
    facing = (n * centre).sum(axis=1) < 0            # normal towards the camera
    ok = facing & (tri[:, :, 2] > 0.05).all(axis=1) & np.isfinite(uv[faces]).all(axis=(1, 2))
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return out
    nn = n[idx] / np.maximum(np.linalg.norm(n[idx], axis=1, keepdims=True), 1e-12)
    view = -centre[idx] / np.linalg.norm(centre[idx], axis=1, keepdims=True)
    shade = 0.25 + 0.75 * np.clip((nn * view).sum(axis=1), 0.0, 1.0)   # headlight Lambert
    order = np.argsort(-centre[idx, 2])                                 # far to near
    pts = np.round(uv[faces[idx]] * 16).astype(np.int32)                # 4 fractional bits
    for k in order:
        colour = tuple(float(c) for c in MESH_COLOUR * shade[k])
        cv2.fillConvexPoly(layer, pts[k], colour, lineType=cv2.LINE_AA, shift=4)
    mask = np.zeros(image.shape[:2], np.uint8)
    cv2.fillPoly(mask, list(pts[order]), 255, shift=4)
    blend = cv2.addWeighted(layer, alpha, image, 1.0 - alpha, 0.0)
    out[mask > 0] = blend[mask > 0]
    return out


def draw_keypoints(image: np.ndarray, camera: Camera, fitted: Mapping[str, np.ndarray],
                   detected: Optional[Person2D] = None, radius: int = 5) -> np.ndarray:
    """Fitted model keypoints (green dots) and the detections (magenta rings), joined by lines."""
    out = image.copy()
    for conv, X in fitted.items():
        uv = camera.project(np.asarray(X))
        det = detected.keypoints.get(conv) if detected is not None else None
        for i, p in enumerate(uv):
            if not np.isfinite(p).all():
                continue
            q = tuple(int(round(v)) for v in p)
            if det is not None and i < len(det) and np.isfinite(det[i]).all() and det[i, 2] > 0:
                d = tuple(int(round(v)) for v in det[i, :2])
                cv2.line(out, q, d, (255, 255, 255), 1, cv2.LINE_AA)
                cv2.circle(out, d, radius + 2, DETECTED_COLOUR, 2, cv2.LINE_AA)
            cv2.circle(out, q, radius, FITTED_COLOUR, -1, cv2.LINE_AA)
    return out


def write_image(path: str | os.PathLike, image: np.ndarray) -> None:
    """PNG/JPEG written through a temporary file, so no half-written picture is left behind."""
    from ..io.atomic_file import write_bytes
    path = Path(path)
    ok, data = cv2.imencode(path.suffix or ".png", image)
    if not ok:
        raise ValueError(f"{path}: OpenCV cannot encode an image of this type")
    write_bytes(path, data.tobytes())

"""The strip of overlay pictures (a run's overlays/<frame>_<camera>.png) as small inline JPEGs."""
from __future__ import annotations

import base64
from pathlib import Path

import numpy as np

THUMB_HEIGHT = 220


def overlay_thumbnails(run_dir: Path, limit: int = 24) -> list[dict]:
    """[{frame, camera, src (data URI)}] for up to `limit` overlays, by frame then camera."""
    import cv2
    folder = run_dir / "overlays"
    out = []
    for path in sorted(folder.glob("*.png"))[:limit] if folder.is_dir() else []:
        image = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if image is None:
            continue
        scale = THUMB_HEIGHT / image.shape[0]
        small = cv2.resize(image, (max(1, int(round(image.shape[1] * scale))), THUMB_HEIGHT), interpolation=cv2.INTER_AREA)
        ok, jpg = cv2.imencode(".jpg", small, [cv2.IMWRITE_JPEG_QUALITY, 80])
        if not ok:
            continue
        frame, _, camera = path.stem.partition("_")
        out.append({"frame": frame, "camera": camera,
                    "src": "data:image/jpeg;base64," + base64.b64encode(np.asarray(jpg).tobytes()).decode()})
    return out

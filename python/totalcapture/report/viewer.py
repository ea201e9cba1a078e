"""The report's 3D viewer: three.js (Debian's libjs-three, read from the system and inlined, so the
page works offline), our viewer.js, and each person's animated GLB inlined as base64."""
from __future__ import annotations

import base64
import json
import os
from pathlib import Path
from typing import Sequence

THREE_DIR = Path(os.environ.get("TOTALCAPTURE_THREE_JS", "/usr/share/javascript/three"))
THREE_FILES = ("three.min.js", "examples/js/loaders/GLTFLoader.js", "examples/js/controls/OrbitControls.js")
VIEWER_JS = Path(__file__).with_name("viewer.js")


def three_js() -> str:
    """three.js and the two example scripts the viewer uses, as one script text."""
    parts = []
    for name in THREE_FILES:
        path = THREE_DIR / name
        if not path.is_file():
            raise FileNotFoundError(f"{path}: three.js not found; install Debian's libjs-three (scripts/setup.sh "
                                    f"does) or point $TOTALCAPTURE_THREE_JS at a folder with {', '.join(THREE_FILES)}")
        parts.append(f"/* {name}, from {THREE_DIR} (libjs-three, MIT licence) */\n" + path.read_text(encoding="utf-8"))
    return "\n".join(parts)


def viewer_html(glbs: Sequence[tuple[str, bytes]], frames: Sequence[int], fps: float, root_joint: str) -> str:
    """The viewer's markup and scripts: a canvas, a play button, a slider over the run's frames."""
    data = {"fps": fps, "frames": [int(f) for f in frames], "root_joint": root_joint,
            "people": [{"name": n, "glb": base64.b64encode(b).decode()} for n, b in glbs]}
    safe = lambda text: text.replace("</script", "<\\/script")      # noqa: E731 (inline scripts stay scripts)
    return (
        '<div class="viewer"><canvas id="tc-canvas" width="960" height="540"></canvas>\n'
        '<div class="controls"><button id="tc-play" type="button">play</button>'
        '<input id="tc-slider" type="range" min="0" max="0" value="0" step="1">'
        '<span id="tc-frame">loading</span></div></div>\n'
        f"<script>{safe(three_js())}</script>\n"
        f"<script>window.TC_VIEWER = {json.dumps(data)};</script>\n"
        f"<script>{safe(VIEWER_JS.read_text(encoding='utf-8'))}</script>\n")

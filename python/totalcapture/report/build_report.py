"""`totalcapture report RUN_DIR`: one self-contained HTML page about a finished run.

    write_report("fit_out/")                 # fit_out/report.html

The page works offline (no network, no files beside it): the plots are inline SVG, the overlays
inline JPEG, the viewer's three.js is Debian's libjs-three inlined, the GLBs base64.
"""
from __future__ import annotations

import datetime
import os
from pathlib import Path
from typing import Optional

import numpy as np

from ..export.glb import glb_document
from ..export.motion import PersonMotion, frame_rate_of, read_motion
from ..export.rig import RigOptions, build_rig
from ..export.run_reader import RunFolder, load_run_model, open_run
from ..io.atomic_file import write_text
from ..model.frank_model import FrankModel
from ..progress import ProgressBar
from .overlays import overlay_thumbnails
from .page import esc, key_values, page, table
from .plots import line_plot
from .series import PersonSeries, person_series
from .viewer import viewer_html

# The viewer shows the plain 4-influence skin: three.js applies only the 8 strongest morph targets.
VIEWER_RIG = RigOptions(corrections=False, fit_frames=40, fit_sampled_poses=20)


def write_report(run_dir: str | os.PathLike, out: Optional[str | os.PathLike] = None, *,
                 model: Optional[FrankModel | str | os.PathLike] = None, fps: Optional[float] = None,
                 progress: bool = False) -> Path:
    """Write the report (default RUN_DIR/report.html) whole or not at all; returns its path."""
    run = open_run(run_dir)
    model = load_run_model(run, model)
    rate = frame_rate_of(run, fps)
    out = Path(out) if out is not None else run.path / "report.html"
    bar = ProgressBar(3 * len(run.people) + 2, "report", enabled=progress)
    motions = []
    for person in run.people:
        motions.append(read_motion(run, model, person, frame_rate=rate))
        bar.advance()
    glbs = []
    for m in motions:
        glbs.append((f"p{m.person}", _glb_bytes(model, m)))
        bar.advance()
    series = [person_series(m) for m in motions]
    sections = [("Inputs and options", _inputs(run, model, motions[0])),
                ("Summary", _summary(run, motions)),
                ("3D viewer", viewer_html(glbs, run.frame_ids, rate[0], model.parts["body"].joint_names[0])
                 + '<p class="muted">Drag to turn, scroll to zoom. The viewer skins on the GPU with three.js, '
                   "which applies the 8 strongest morph targets of a frame.</p>")]
    for s in series:
        sections.append((f"Person {s.person}", _person_plots(s)))
        bar.advance()
    sections.append(("Failures and input changes", _failures(run, motions)))
    sections.append(("Overlays", _overlays(run)))
    bar.advance()
    text = page(f"totalcapture run: {run.path.name}",
                f"{run.path.resolve()} · {len(run.frame_ids)} frames · {len(motions)} people · "
                f"written {datetime.datetime.now().isoformat(timespec='seconds')}", sections)
    write_text(out, text)
    bar.finish()
    return out


def _glb_bytes(model: FrankModel, motion: PersonMotion) -> bytes:
    rig = build_rig(model, motion, VIEWER_RIG)
    return b"".join(glb_document(rig, f"p{motion.person}", {"person": motion.person}).save_to_bytes())


def _inputs(run: RunFolder, model: FrankModel, motion: PersonMotion) -> str:
    r = run.run
    head = {"run": str(run.path.resolve()), "kind": r.get("format"), "finished": run.finished_file,
            "model": r.get("model"), "model key": r.get("model_key", "(not recorded)"),
            "source": r.get("source"), "frames": len(run.frame_ids),
            "frame rate": f"{motion.frame_rate:.3f} fps ({motion.frame_rate_source})",
            "identity frames": r.get("identity_frames")}
    out = key_values(head) + "<h3>Inputs</h3>" + key_values(r.get("inputs") or {})
    for name, key in (("Fit options", "fit_options"), ("Triangulation options", "triangulation_options")):
        if r.get(key):
            out += f"<details><summary>{name}</summary>{key_values(r[key])}</details>"
    return out


def _summary(run: RunFolder, motions: list[PersonMotion]) -> str:
    s = run.finished
    rows = []
    for m in motions:
        cams = {c: float(np.nanmedian(v)) for c, v in m.reprojection_px.items() if np.isfinite(v).any()}
        rows.append((f"p{m.person}", int(m.fitted.sum()), m.status.count("failed"), m.status.count("absent"),
                     ", ".join(f"{c} {v:.1f}" for c, v in cams.items()) or "-"))
    out = table(rows, ("person", "fitted frames", "failed", "absent", "median reprojection per camera (px)"))
    keep = ({k: s[k] for k in ("frames", "fits", "failed", "fit_seconds_median", "reprojection_median_px",
                               "fits_with_input_changes", "seconds_total") if k in s}
            if run.finished_file == "summary.json" else
            {k: v for k, v in s.items() if isinstance(v, (str, int, float)) and not k.startswith("format")})
    tri = s.get("triangulation") or {}
    if tri:
        keep["triangulation reprojection median (px)"] = tri.get("reprojection_median_px")
        keep["cameras left out"] = ", ".join(f"{e['camera']} ({e['reason']})" for e in tri.get("excluded_cameras", [])) or "none"
    return out + f"<h3>{esc(run.finished_file)}</h3>" + key_values(keep)


def _person_plots(s: PersonSeries) -> str:
    failed = s.failed_frames
    parts = []
    if s.reprojection_px:
        parts.append(line_plot(s.frames, s.reprojection_px, "median px", "reprojection of the fitted keypoints, per camera",
                               failed))
    if s.acceleration_mm:
        parts.append(line_plot(s.frames, s.acceleration_mm, "mm / frame²",
                               "fitted keypoints' acceleration |x[t+1] - 2x[t] + x[t-1]| (mean over keypoints)", failed))
    if s.term_costs:
        parts.append(line_plot(s.frames, s.term_costs, "cost", "final cost per term", failed, log=True))
    note = f'<p class="warn">{len(failed)} frames without a fit (grey bands).</p>' if len(failed) else ""
    return note + "".join(f'<div class="plot">{p}</div>' for p in parts)


def _failures(run: RunFolder, motions: list[PersonMotion]) -> str:
    rows = [(int(f), f"p{m.person}", text) for m in motions for f, notes in sorted(m.notes.items()) for text in notes]
    tri = (run.finished.get("triangulation") or {}).get("warnings", [])
    out = table(rows, ("frame", "person", "what")) if rows else "<p>No failed fits and no input changes.</p>"
    return out + ("<h3>Triangulation warnings</h3>" + table([(w,) for w in tri]) if tri else "")


def _overlays(run: RunFolder) -> str:
    thumbs = overlay_thumbnails(run.path)
    if not thumbs:
        return '<p class="muted">This run has no overlays (fit with --videos to draw them).</p>'
    figs = "".join(f'<figure><img src="{t["src"]}" alt="frame {esc(t["frame"])} {esc(t["camera"])}">'
                   f'<figcaption>frame {esc(t["frame"])}, {esc(t["camera"])}</figcaption></figure>' for t in thumbs)
    return f'<div class="strip">{figs}</div>'

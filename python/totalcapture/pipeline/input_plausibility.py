"""A capture's keypoints judged as a whole before any fitting (cpp/solver/keypoint_plausibility
on a sample of its frames): when most sampled frames agree on a verdict, the capture is refused
naming its source, instead of every frame failing or carrying the same warning:

  * a wrong unit (each frame's fit would be refused), or a set refused outright (confidences
    beyond [0, 1], a shape that is no convention's);
  * another reading of the points (BODY_25 read as BODY_25B, a hand in reverse order) whose
    bones agree far better than as given;
and warned when most sampled frames' bones disagree with each other (the median dispersion
beyond the core's kMaxDispersion): points in no layout the model knows, or very noisy ones (the
hands of a rendered sequence seen by 3 cameras at 640x480: 0.42; real captures 0.07-0.21; one
webcam frame 1.0), which the fit's own checks judge frame by frame.
"""
from __future__ import annotations

import numpy as np

from ..fitting.fit_error import FitError
from ..fitting.frame_fit import _core_of, _core_sets
from ..fitting.input_check import check_keypoints
from ..model.frank_model import FrankModel
from .people_frames import PeopleFrames

SAMPLE_FRAMES = 24            # evenly spread frames judged
MIN_AGREEING = 2              # a verdict given by at least this many of them, and by half of those judged
KINDS = ("problem", "layout", "scatter")   # refused sets, better readings, scattered bones


def _sample(people: PeopleFrames) -> list[dict]:
    ids = people.frame_ids()
    picks = sorted({ids[int(i)] for i in np.linspace(0, len(ids) - 1, min(SAMPLE_FRAMES, len(ids))).round()})
    return [pf.keypoints for f in picks for pf in people.frames[f]]


def _verdicts(model: FrankModel, core, keypoints: dict) -> dict[str, dict]:
    """convention -> {"judged", "problem", "layout", "scatter"} for one person-frame ("*": refused)."""
    kp = {c: a for c, a in keypoints.items() if c in model.keypoint_info}
    if not kp:
        return {}
    try:
        checked = check_keypoints(model, kp)
    except FitError as e:
        return {"*": {"judged": {"problem": True, "layout": False, "scatter": False}, "problem": str(e),
                      "layout": "", "scatter": ""}}
    out = {}
    for name, p in core.keypoint_plausibility(_core_sets(model, checked)).items():
        out[name] = {"judged": {"problem": bool(p["bones"]) or bool(np.isfinite(p["spread_scale"])),
                                "layout": p["layout_judged"], "scatter": p["layout_judged"]},
                     "problem": p["problem"], "layout": p["layout_warning"], "scatter": p["layout_problem"]}
    return out


def check_capture_keypoints(model: FrankModel, people: PeopleFrames, hint: str = "") -> list[str]:
    """ValueError naming `people.source` when most sampled frames share a wrong unit, a refused set
    or a better reading; `hint` is added to the message (what to check in the reader's arguments).
    Returns the warnings: conventions whose bones disagree in most sampled frames."""
    if not people.frame_ids():
        return []
    core = _core_of(model)
    judged: dict[tuple[str, str], int] = {}
    found: dict[tuple[str, str], list[str]] = {}
    for keypoints in _sample(people):
        for name, v in _verdicts(model, core, keypoints).items():
            for kind in KINDS:
                judged[name, kind] = judged.get((name, kind), 0) + bool(v["judged"][kind])
                if v[kind]:
                    found.setdefault((name, kind), []).append(v[kind])
    warnings = []
    for (name, kind), messages in sorted(found.items(), key=lambda kv: KINDS.index(kv[0][1])):
        n = judged.get((name, kind), 0)
        if len(messages) < MIN_AGREEING or 2 * len(messages) < n:
            continue
        if kind == "scatter":
            warnings.append(f"{people.source}: {len(messages)} of {n} frames sampled say: "
                            f"{sorted(messages)[len(messages) // 2]}" + (f" ({hint})" if hint else ""))
            continue
        raise ValueError(f"{people.source}: {len(messages)} of {n} frames sampled say: {messages[0]}"
                         + (f" ({hint})" if hint else ""))
    return warnings

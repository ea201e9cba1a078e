"""The report's plots as inline SVG (matplotlib, Agg): no files, no scripts, crisp at any zoom."""
from __future__ import annotations

import io
from typing import Mapping, Optional

import numpy as np


def _figure(width_in: float = 10.0, height_in: float = 2.8):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(width_in, height_in), dpi=100)
    return plt, fig, ax


def _svg(plt, fig) -> str:
    buf = io.StringIO()
    fig.tight_layout()
    fig.savefig(buf, format="svg")
    plt.close(fig)
    text = buf.getvalue()
    return text[text.index("<svg"):]                      # drop the XML prologue: inline in HTML


def line_plot(frames: np.ndarray, series: Mapping[str, np.ndarray], ylabel: str, title: str,
              failed: Optional[np.ndarray] = None, log: bool = False, max_lines: int = 12) -> str:
    """One line per series over the run's frames; failed frames as grey bands."""
    plt, fig, ax = _figure()
    peak = {k: float(np.nanmax(np.abs(v), initial=0.0)) for k, v in series.items()}
    top = max(peak.values(), default=0.0)
    # On a log axis, terms a million times below the largest are flat noise: named, not drawn.
    floor = top * 1e-6 if log else -np.inf
    shown = {k: v for k, v in series.items() if peak[k] > floor}
    ranked = sorted(shown.items(), key=lambda kv: -peak[kv[0]])[:max_lines]
    for name, y in ranked:
        y = np.asarray(y, dtype=float)
        if log:
            y = np.where(y > floor, y, np.nan)
        ax.plot(frames, y, lw=1.0, label=name)
    for f in (failed if failed is not None else []):
        ax.axvspan(f - 0.5, f + 0.5, color="0.8", lw=0)
    if log:
        ax.set_yscale("log")
    ax.set_xlabel("frame")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    if ranked:
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), framealpha=0.8)
    left_out = [k for k in series if k not in dict(ranked)]
    if left_out:
        why = "below a millionth of the largest" if log else "smaller"
        ax.text(0.0, -0.36, f"not drawn ({why}): {', '.join(left_out)}"[:160], transform=ax.transAxes, fontsize=7)
    return _svg(plt, fig)

"""The error of a frame that cannot be fitted."""
from __future__ import annotations


class FitError(ValueError):
    """The frame cannot be fitted (too few keypoints, wrong units or layout, unknown convention)."""

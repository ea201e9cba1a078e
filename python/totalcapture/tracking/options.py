"""Options of the tracker's image input and optical flow, each with its default and why.

Flat on purpose: these fields are meant to move into the C++ options struct as they are.
"""
from __future__ import annotations

from dataclasses import dataclass

FLOW_METHODS = ("dis", "lk", "rlof")
DIS_PRESETS = ("ultrafast", "fast", "medium")


@dataclass(frozen=True)
class FlowOptions:
    method: str = "lk"
    """"lk" (sparse pyramidal Lucas-Kanade at the points), "dis" (dense DIS, sampled bilinearly
    at the points) or "rlof" (sparse robust local flow, opencv-contrib)."""
    fb_threshold_px: float = 2.0
    """A point is kept only if flowing it forward and its target back lands within this many
    pixels of where it started (METHOD.md 5; MonocularTotalCapture uses 2 px). Flow through an
    occlusion or a textureless patch rarely comes back."""
    min_correlation: float = 0.8
    """A kept point's correlation_window_px patch in `next`, round its target, must correlate
    with its patch in `prev` (normalised cross-correlation: a change of brightness does not
    count) by at least this. Where the point has been covered nothing matches, so LK and DIS
    stay near the start both ways and the round trip passes (the forward-backward check alone
    kept 30-70 % of the points a moving block covers in tests/python/test_tracking_flow.py);
    the patch at the target then shows the occluder. -1 switches the check off."""
    correlation_window_px: int = 15
    """Side (full-size pixels) of the patches min_correlation compares, sampled from the pictures
    at half size (a 7x7 patch for 15: a quarter of the cost). Two unrelated patches of smooth
    texture correlate by chance the less, the bigger they are (full size: median 0.2, p90 0.86
    at 9 px; 0.13 / 0.73 at 15 px in the test's block)."""
    min_texture: float = 1.0
    """Weakest gradient (grey levels per pixel, RMS over a texture_window_px window: the square
    root of the structure tensor's smaller eigenvalue) a point needs. Below it the patch is flat
    or an edge, where flow is ill-defined (aperture problem) yet often comes back consistently,
    so the forward-backward check alone would keep it. On pose2sim's videos (1088x1920; skin,
    black shorts) LK and DIS agree to a median 0.2 px at 1-1.5, 0.46 px at 0.5-1 and 1.3 px
    under 0.5 (docs/tracking.md); noise of 1.5 grey levels alone gives ~0.6."""
    texture_window_px: int = 9
    """Side of the window over which min_texture is measured (about DIS's patch, half LK's window)."""
    roi_margin_px: float = 96.0
    """Flow is computed on the box around the points (and their targets) grown by this many
    pixels, not on the whole frame: the person covers a fifth of a 1088x1920 view. Must exceed
    the largest motion between frames plus the methods' context (LK: window / 2 at the coarsest
    level). 0 uses the whole frame."""
    lk_window_px: int = 21
    """Lucas-Kanade window side (pixels, odd), at every pyramid level."""
    lk_levels: int = 3
    """Pyramid levels above the full image for LK and RLOF (3: motions up to ~8x the window / 2)."""
    lk_iterations: int = 30
    """LK iterations per level (stops earlier when the step falls under 0.01 px)."""
    dis_preset: str = "medium"
    """DIS preset: "ultrafast", "fast" or "medium" (more patches and refinement, slower)."""
    downscale: float = 1.0
    """DIS only: compute the dense field on the image shrunk by this factor (1, 1.5, 2...), and
    scale the flow back; points and targets stay in full-resolution pixels."""

    def __post_init__(self) -> None:
        if self.method not in FLOW_METHODS:
            raise ValueError(f"FlowOptions.method: expected one of {', '.join(FLOW_METHODS)}, got {self.method!r}")
        if self.dis_preset not in DIS_PRESETS:
            raise ValueError(f"FlowOptions.dis_preset: expected one of {', '.join(DIS_PRESETS)}, "
                             f"got {self.dis_preset!r}")
        for name in ("fb_threshold_px", "downscale"):
            if not getattr(self, name) > 0:
                raise ValueError(f"FlowOptions.{name}: expected a positive number, got {getattr(self, name)!r}")
        if self.downscale < 1:
            raise ValueError(f"FlowOptions.downscale: expected >= 1 (a shrink factor), got {self.downscale!r}")
        if not -1 <= self.min_correlation <= 1:
            raise ValueError(f"FlowOptions.min_correlation: expected -1..1, got {self.min_correlation!r}")
        if not self.min_texture >= 0 or not self.roi_margin_px >= 0:
            raise ValueError("FlowOptions.min_texture and roi_margin_px: expected >= 0")
        if self.lk_window_px < 3 or self.lk_window_px % 2 == 0:
            raise ValueError(f"FlowOptions.lk_window_px: expected an odd size >= 3, got {self.lk_window_px!r}")
        for name in ("texture_window_px", "correlation_window_px"):
            if getattr(self, name) < 3 or getattr(self, name) % 2 == 0:
                raise ValueError(f"FlowOptions.{name}: expected an odd size >= 3, got {getattr(self, name)!r}")
        if not 0 <= self.lk_levels <= 8 or self.lk_iterations < 1:
            raise ValueError("FlowOptions.lk_levels: expected 0..8; lk_iterations: expected >= 1")


@dataclass(frozen=True)
class FrameCheckOptions:
    size_tolerance_px: int = 16
    """A video whose frame differs from its calibration's image size by at most this many pixels
    in each direction (same orientation) is used as it is, pixel for pixel, with a warning:
    encoders pad or crop to multiples of 16 (pose2sim: calibration 1088x1920, two of its videos
    1080x1920). A larger difference, or a portrait/landscape swap, leaves that view out."""
    rate_tolerance: float = 0.01
    """A frame rate more than this fraction away from the other cameras' median, or from the
    detections' rate, is warned about (59.94 against 60 is 0.1 %)."""

    def __post_init__(self) -> None:
        if self.size_tolerance_px < 0 or not self.rate_tolerance >= 0:
            raise ValueError("FrameCheckOptions: size_tolerance_px and rate_tolerance: expected >= 0")

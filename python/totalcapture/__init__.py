"""totalcapture: whole-body (body, hands, face) capture on free MakeHuman-based models.

Conventions (docs/DESIGN.md): metres; right-handed, +Z up, the character faces -Y, its left is
+X; rotations are angle-axis in radians, local to the parent joint.
"""
from __future__ import annotations

__version__ = "0.1.0"

from .io.model_file import ModelFileError, read_model_file, write_model_file
from .model.part_model import PartModel
from .model.frank_model import FrankModel
from ._core import ImageInputOptions, OpticalFlowOptions, VisibilityOptions
from .fitting import FitError, FitOptions, FitResult, IcpOptions, TrackOptions, fit_frame

__all__ = ["PartModel", "FrankModel", "fit_frame", "track", "FitOptions", "IcpOptions", "TrackOptions", "OpticalFlowOptions",
           "ImageInputOptions", "VisibilityOptions", "FitResult", "FitError", "ModelFileError",
           "read_model_file", "write_model_file", "__version__"]


def __getattr__(name: str):
    # `track` pulls in the pipeline (OpenCV, the readers): imported on first use, not with the package.
    if name == "track":
        from .pipeline.run_track import run_track
        return run_track
    raise AttributeError(f"module 'totalcapture' has no attribute {name!r}")

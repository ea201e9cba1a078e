"""What users take home from a run: animated skinned GLB, BVH, NPZ parameters, PLY sequences."""
from .export_run import FORMATS, export_run
from .npz import MotionFile, load_motion
from .run_reader import RunError

__all__ = ["FORMATS", "export_run", "load_motion", "MotionFile", "RunError"]

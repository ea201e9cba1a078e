"""How well a fitted mesh matches the ground truth: silhouette overlap in the studio's cameras
(the paper's table), surface distances, and pictures of the overlaps."""
# overlap_picture() and surface_distance() stay in their modules of the same names: re-exported
# here they would hide those modules.
from .overlap_picture import overlap_sheet, write_png
from .silhouettes import OverlapStats, SilhouetteOverlap, SilhouetteRenderer, overlaps
from .surface_distance import MeshDistance, SurfaceDistance, point_triangle_distance

__all__ = ["overlap_sheet", "write_png", "OverlapStats", "SilhouetteOverlap", "SilhouetteRenderer", "overlaps",
           "MeshDistance", "SurfaceDistance", "point_triangle_distance"]

"""Point clouds: the PointCloud type, merging, and depth-map back-projection."""
from .cloud import PointCloud, merge_clouds
from .depth_backprojection import backproject_depth
from .pixel_rays import rays_on_unit_plane

__all__ = ["PointCloud", "merge_clouds", "backproject_depth", "rays_on_unit_plane"]

"""Pictures of meshes and keypoints (matplotlib, headless)."""
from .mesh_render import render_meshes

__all__ = ["render_meshes"]

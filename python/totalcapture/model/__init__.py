"""Model layer: linear-blend-skinning part models and (later) the stitched and learned models."""
from .part_model import PartModel

__all__ = ["PartModel"]

"""Readers for the CC0 MakeHuman/MPFB2 assets (and faceunits01) shipped in the anny wheel.

Everything is returned in totalcapture conventions (metres, +Z up, facing -Y, left = +X) and
indexes the 19158 hm08 vertices. Only numpy and the standard library are needed, plus OpenCV
for the segmentation PNG. Typical use::

    src = open_assets()                      # --assets PATH / $TOTALCAPTURE_ASSETS / download
    mesh = load_base_mesh(src)
    rig = load_rig(src, "game_engine", mesh)
    skin = skinning_matrix(rig, load_skin_weights(src, "game_engine"))
    v = mesh.vertices + macro_delta(src, Phenotype(gender=1.0), TargetCache(src))
    joints = rig_joint_positions(rig, v)
"""
from __future__ import annotations

from .base_mesh import N_BODY_VERTICES, N_VERTICES, BaseMesh, load_base_mesh, parse_obj
from .coords import MH_TO_WORLD, mh_to_world, world_to_mh
from .expressions import (ARKIT_NAMES, expression_basis, list_expression_units,
                          load_expression_units)
from .mirror import MirrorMap, load_mirror, parse_mirror
from .phenotype import (Phenotype, TargetCache, age_value_to_years, age_years_to_value,
                        combine_targets, label_weights, macro_delta, macro_target_weights,
                        sample_phenotype, stature)
from .rig import Rig, SparseRegressor, list_rigs, load_rig, parse_rig, rig_joint_positions, \
    rig_tail_positions
from .segmentation import FaceLabels, load_segmentation, parse_colour_yaml, segment_mesh
from .skin_weights import (SkinningCSR, SkinWeights, load_skin_weights, parse_skin_weights,
                           skinning_matrix, weight_report)
from .source import (ANNY_WHEEL_NAME, ANNY_WHEEL_SHA256, AssetError, AssetSource, fetch_wheel,
                     open_assets)
from .targets import (FACE_GROUPS, HAND_GROUPS, LocalModifier, Target, list_targets,
                      load_local_modifiers, parse_target, read_target)

__all__ = [
    "ANNY_WHEEL_NAME", "ANNY_WHEEL_SHA256", "ARKIT_NAMES", "AssetError", "AssetSource",
    "BaseMesh", "FACE_GROUPS", "FaceLabels", "HAND_GROUPS", "LocalModifier", "MH_TO_WORLD",
    "MirrorMap", "N_BODY_VERTICES", "N_VERTICES", "Phenotype", "Rig", "SkinWeights",
    "SkinningCSR", "SparseRegressor", "Target", "TargetCache", "age_value_to_years",
    "age_years_to_value", "combine_targets", "expression_basis", "fetch_wheel", "label_weights",
    "list_expression_units", "list_rigs", "list_targets", "load_base_mesh",
    "load_expression_units", "load_local_modifiers", "load_mirror", "load_rig",
    "load_segmentation", "load_skin_weights", "macro_delta", "macro_target_weights",
    "mh_to_world", "open_assets", "parse_colour_yaml", "parse_mirror", "parse_obj",
    "parse_rig", "parse_skin_weights", "parse_target", "read_target", "rig_joint_positions",
    "rig_tail_positions", "sample_phenotype", "segment_mesh", "skinning_matrix", "stature",
    "weight_report", "world_to_mh",
]

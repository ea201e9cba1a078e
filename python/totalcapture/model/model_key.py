"""A short key naming what a stitched model is: what it was built from and with which options,
and its parameter layout. Runs record it, so results are never read with another model."""
from __future__ import annotations

import hashlib
import json

from .adam_model import AdamModel
from .frank_model import FrankModel


def model_key(model: FrankModel | AdamModel) -> str:
    """16 hex digits over the model's build options, asset digest, format and parameter blocks."""
    meta = model.metadata
    key = {"build_options": meta.get("build_options"), "assets": (meta.get("source") or {}).get("sha256"),
           "format_version": meta.get("format_version"),
           "blocks": [[b["name"], b["size"]] for b in model.blocks]}
    if meta.get("kind") == "learned":   # Adam: what it was learned from, too
        adam = meta.get("adam") or {}
        key["learned"] = [adam.get("frank_sha256"), adam.get("options"), adam.get("real_data_sha256")]
    return hashlib.sha256(json.dumps(key, sort_keys=True, default=str).encode()).hexdigest()[:16]

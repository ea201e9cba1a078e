"""Find and apply the JSON Schemas in data_schema/ (the one source of truth for file formats)."""
from __future__ import annotations

import json
import os
from functools import lru_cache
from pathlib import Path
from typing import Any

import jsonschema

_HERE = Path(__file__).resolve().parent


def schema_dir() -> Path:
    """The installed copy (wheel) or, in a source checkout, the repository's data_schema/."""
    for candidate in (_HERE / "data_schema", _HERE.parent.parent / "data_schema"):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError("data_schema/ not found next to the totalcapture package")


@lru_cache(maxsize=None)
def load_schema(name: str) -> dict[str, Any]:
    path = schema_dir() / f"{name}.schema.json"
    with open(path, encoding="utf-8") as f:
        return json.load(f)


@lru_cache(maxsize=None)
def _validator(name: str) -> jsonschema.Draft202012Validator:
    return jsonschema.Draft202012Validator(load_schema(name))


def validate(instance: Any, name: str, where: str) -> None:
    """Validate against schema `name`; raise ValueError naming `where` and the offending field."""
    validator = _validator(name)
    errors = sorted(validator.iter_errors(instance), key=lambda e: list(e.absolute_path))
    if errors:
        err = errors[0]
        field = "/".join(str(p) for p in err.absolute_path) or "(top level)"
        raise ValueError(f"{where}: {field}: {err.message}")


def validate_written(instance: Any, name: str, where: str) -> None:
    """validate() for what we write ourselves, when TOTALCAPTURE_CHECK_WRITES=1 (the tests set it):
    every file we read is validated; checking our own per-frame output on every write costs a
    quarter of a tracked frame's time, for a guarantee the tests already give."""
    if os.environ.get("TOTALCAPTURE_CHECK_WRITES") == "1":
        validate(instance, name, where)

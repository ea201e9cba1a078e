"""Read a JSON or TOML file into Python objects, with errors that name the file."""
from __future__ import annotations

import json
import os
import tomllib
from pathlib import Path
from typing import Any


def read_text(path: str | os.PathLike) -> str:
    path = Path(path)
    try:
        return path.read_text(encoding="utf-8")
    except OSError as e:
        raise ValueError(f"{path}: cannot read: {e.strerror or e}") from None
    except UnicodeDecodeError as e:
        raise ValueError(f"{path}: not UTF-8 text: {e}") from None


def read_json(path: str | os.PathLike) -> Any:
    try:
        return json.loads(read_text(path))
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: not valid JSON: {e}") from None


def read_versioned_json(path: str | os.PathLike, schema: str, newest: tuple[int, int]) -> dict[str, Any]:
    """A JSON file of one of our formats: checked against data_schema/<schema>.schema.json and
    refused when its format_version is newer than this reader (`newest`)."""
    from ..schemas import validate
    data = read_json(path)
    validate(data, schema, str(path))
    if tuple(data["format_version"]) > tuple(newest):
        raise ValueError(f"{path}: format_version: {data['format_version']} is newer than this reader")
    return data


def read_toml(path: str | os.PathLike) -> dict[str, Any]:
    try:
        return tomllib.loads(read_text(path))
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"{path}: not valid TOML: {e}") from None

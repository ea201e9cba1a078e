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


class DuplicateKeyError(ValueError):
    """A JSON object naming one key twice (json would keep the last without a word)."""


def unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """object_pairs_hook refusing a key given twice in one object."""
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            others = ", ".join(k for k in out if k != key)[:80]
            raise DuplicateKeyError(f"key {key!r} appears twice in one object (its other keys: {others or 'none'})")
        out[key] = value
    return out


def parse_json(text: str, where: str) -> Any:
    """JSON text, refusing duplicate keys; errors open with `where` (the file)."""
    try:
        return json.loads(text, object_pairs_hook=unique_keys)
    except DuplicateKeyError as e:
        raise ValueError(f"{where}: {e}") from None
    except json.JSONDecodeError as e:
        raise ValueError(f"{where}: not valid JSON: {e}") from None


def read_json(path: str | os.PathLike) -> Any:
    return parse_json(read_text(path), str(path))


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

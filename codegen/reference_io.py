"""Input of the reference tools (``ipopt-*``, ``hpipm-qp``): one error type and the JSON reader."""

from __future__ import annotations

import json


class InputError(Exception):
    """Bad JSON input (the message names the file and the field)."""


def read_json_object(path: str) -> dict:
    """The JSON object in ``path``; `InputError` names the file (and line) otherwise."""
    try:
        with open(path) as fh:
            data = json.load(fh)
    except OSError as exc:
        raise InputError(f"{path}: cannot read: {exc.strerror}") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}:{exc.lineno}: invalid JSON: {exc.msg}") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: top level must be an object")
    return data

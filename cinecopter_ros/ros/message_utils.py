"""Message types by name and messages as plain data (what `topic echo`, the recorder and the JSON outputs need)."""
from __future__ import annotations

import array
import importlib

import numpy as np


def import_type(type_name: str):
    """The message/service/action class for 'pkg/msg/Type' (or 'pkg/Type', taken as a message)."""
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3:
        raise ValueError(f"type {type_name!r}: expected pkg/msg/Type")
    pkg, kind, name = parts
    try:
        return getattr(importlib.import_module(f"{pkg}.{kind}"), name)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"type {type_name!r} is not installed") from exc


def to_plain(msg):
    """A message as nested dicts/lists of Python scalars, fields in definition order."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {name: to_plain(getattr(msg, name)) for name in msg.get_fields_and_field_types()}
    if isinstance(msg, (list, tuple)):
        return [to_plain(v) for v in msg]
    if isinstance(msg, np.ndarray):
        return msg.tolist()
    if isinstance(msg, array.array):
        return msg.tolist()
    if isinstance(msg, bytes):
        return list(msg)
    if isinstance(msg, np.generic):
        return msg.item()
    return msg

"""Message classes by type name (``pkg/msg/Type``), imported from the installed Python packages."""

from __future__ import annotations

import importlib

from .schema import UnknownMessageTypeError, split_type


def message_class(msgtype: str):
    """The generated class of ``pkg/msg/Type``; UnknownMessageTypeError if it is not installed."""
    pkg, ns, name = split_type(msgtype)
    try:
        module = importlib.import_module(f"{pkg}.{ns}")
        cls = getattr(module, name)
    except (ImportError, AttributeError):
        raise UnknownMessageTypeError(
            f"message type {msgtype!r} is not installed here (no Python module {pkg}.{ns}.{name})") from None
    return cls

"""Frozen dataclass instances built on hot paths (one rule for both users: :func:`powergrasp.optimize.optimize`'s
result, a contacts file's :class:`~powergrasp.spec.ContactSpec`)."""

from __future__ import annotations

from typing import TypeVar

T = TypeVar("T")

_new, _set = object.__new__, object.__setattr__


def frozen_record(cls: type[T], fields: dict) -> T:
    """An instance of the frozen dataclass ``cls`` whose ``__dict__`` is ``fields`` (every field by name, values
    already checked): what its generated ``__init__`` does, which validates nothing, without one
    ``object.__setattr__`` per field (a few microseconds for twenty). Pass a dict display, not keywords: a call
    with twenty keywords costs three times as much."""
    obj = _new(cls)
    _set(obj, "__dict__", fields)
    return obj

"""Exception family of powergrasp.

Every error a user can cause carries the file, the field and a hint, so the
command line can print one clear line and pick a distinct exit code:

* :class:`InputError` (exit code 2): the input files or arguments are invalid.
* :class:`InfeasibleError` (exit code 3): the input is valid but the grasp
  problem it poses has no solution (a load no contact force can resist, no
  strictly feasible set of grasp forces, ...).
"""

from __future__ import annotations

import re
from typing import Any, Iterable

__all__ = [
    "PowerGraspError", "InputError", "InfeasibleError", "excerpt", "escape", "key_text", "suggest", "got", "value_kind",
    "one_of", "EXCERPT_CHARS",
]

EXCERPT_CHARS = 60
"""The most characters of a user's value that a message quotes (:func:`excerpt`)."""

_CONTROL = re.compile(r"[\x00-\x1f\x7f-\x9f\u2028\u2029]")


def escape(text: object) -> str:
    """``text`` with every control character (newline, ESC, ...) written as a visible escape (``\\n``, ``\\x1b``).

    A message is always one line on a terminal: nothing a user writes in a file can start a
    new stderr line or move the cursor.
    """
    s = str(text)
    if not _CONTROL.search(s):
        return s
    return _CONTROL.sub(lambda m: m.group().encode("unicode_escape").decode("ascii"), s)


def excerpt(value: Any, limit: int = EXCERPT_CHARS) -> str:
    """A short, bounded, one-line ``repr``-like excerpt of a user's value for an error message.

    Containers are walked with a budget of ``limit`` characters, never expanded in full (a YAML
    alias bomb or a huge list costs O(limit)); long strings and numbers are cut with ``...``.
    """
    parts: list[str] = []
    budget = [limit + 1]

    def put(s: str) -> bool:
        if budget[0] <= 0:
            return False
        parts.append(s[: budget[0]])
        budget[0] -= len(s)
        return budget[0] > 0

    def walk(v: Any, depth: int) -> bool:
        if isinstance(v, dict):
            if not put("{"):
                return False
            for i, (k, x) in enumerate(v.items()):
                if (i and not put(", ")) or not walk(k, depth + 1) or not put(": ") or not walk(x, depth + 1):
                    return False
            return put("}")
        if isinstance(v, (list, tuple)):
            if not put("["):
                return False
            for i, x in enumerate(v):
                if (i and not put(", ")) or not walk(x, depth + 1):
                    return False
            return put("]")
        if isinstance(v, int) and not isinstance(v, bool) and v.bit_length() > 200:
            return put(f"<integer of {len(str(abs(v))) if v.bit_length() < 4000 else 'over 1000'} digits>")
        if isinstance(v, str):
            text = repr(v[: budget[0] + 1])
        elif isinstance(v, float | int | bool) or v is None:
            text = str(v)
        else:
            text = f"<{type(v).__name__}>"
        return put(text[: budget[0] + 1])

    walk(value, 0)
    s = escape("".join(parts))
    if len(s) > limit:
        s = s[: max(0, limit - 3)] + "..."
    return s


def key_text(key: object, limit: int = EXCERPT_CHARS) -> str:
    """A mapping key as it appears in a field path (``contacts[0].<key>``): a string unquoted and
    cut to ``limit`` characters, any other value by :func:`excerpt`."""
    if not isinstance(key, str):
        return excerpt(key, limit)
    return key if len(key) <= limit else key[: max(0, limit - 3)] + "..."


def suggest(name: object, choices: Iterable[object]) -> str | None:
    """A hint naming the closest valid choices (``did you mean 'x'?``), all of them when few, or ``None``.

    ``name`` is what the user wrote (any value: a non-string is compared by its :func:`excerpt`).
    """
    text = name if isinstance(name, str) else excerpt(name)
    import difflib  # here: only a message that suggests needs it

    options = [str(c) for c in choices]
    close = difflib.get_close_matches(text[:200], options, n=3, cutoff=0.5)
    if close:
        return "did you mean " + " or ".join(repr(c) for c in close) + "?"
    if options and len(options) <= 12:
        return "valid: " + ", ".join(options)
    return None


def value_kind(value: Any) -> str:
    """A user-facing type name: ``a list``, ``a mapping``, ``a string``, ``nothing`` ..."""
    if value is None:
        return "nothing"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, (list, tuple)):
        return "a list"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, (int, float)):
        return "a number"
    return f"a {type(value).__name__}"


def one_of(choices: tuple[str, ...]) -> str:
    """``a or b`` / ``one of a, b, c``."""
    if len(choices) == 2:
        return f"{choices[0]} or {choices[1]}"
    return "one of " + ", ".join(choices)


def got(value: Any) -> str:
    """What the user wrote, for ``..., got <this>``: short, bounded, with its kind when not obvious."""
    if value is None:
        return "nothing (an empty value)"
    if isinstance(value, (list, tuple, dict)):
        return f"{value_kind(value)} {excerpt(value)}"
    return excerpt(value)


class PowerGraspError(Exception):
    """Base class of all powergrasp errors.

    Attributes:
        file: The file the error is about, or ``None``.
        field: The field (dotted path such as ``contacts[1].normal``), or ``None``.
        message: What is wrong.
        hint: Optional suggestion to fix it.
    """

    exit_code = 1

    def __init__(
        self,
        message: str,
        *,
        file: str | None = None,
        field: str | None = None,
        hint: str | None = None,
    ) -> None:
        self.message = message
        self.file = None if file is None else str(file)
        self.field = field
        self.hint = hint
        super().__init__(self.one_line())

    def one_line(self) -> str:
        """The error as one line: ``file: field: message (hint)``."""
        parts = [escape(p) for p in (self.file, self.field) if p]
        text = ": ".join(parts + [escape(self.message)])
        if self.hint:
            text += f" ({escape(self.hint)})"
        return text


class InputError(PowerGraspError, ValueError):
    """Invalid input: a missing file, bad YAML, a field of the wrong shape, ..."""

    exit_code = 2


class InfeasibleError(PowerGraspError):
    """A valid grasp problem without solution (load not resistible, no feasible forces).

    Besides those of :class:`PowerGraspError`, the data the message is made from (``None`` or empty
    when it does not apply), so that a program need not parse the text:

    Attributes:
        load: The load w (force; moment) that cannot be resisted, a tuple of 6 floats.
        active: The constraints that cannot be met together, as ``contact.constraint`` names.
        best_margin: The best smallest normalised margin phase 1 found (``<= 0``) [x f_max].
        residual: The relative equilibrium residual of a load with a part outside R(G).
        tolerance: The tolerance that residual exceeds.
    """

    exit_code = 3

    def __init__(
        self,
        message: str,
        *,
        file: str | None = None,
        field: str | None = None,
        hint: str | None = None,
        load: Any = None,
        active: tuple[str, ...] = (),
        best_margin: float | None = None,
        residual: float | None = None,
        tolerance: float | None = None,
    ) -> None:
        super().__init__(message, file=file, field=field, hint=hint)
        self.load = None if load is None else tuple(float(x) for x in load)
        self.active = tuple(active)
        self.best_margin = best_margin
        self.residual = residual
        self.tolerance = tolerance

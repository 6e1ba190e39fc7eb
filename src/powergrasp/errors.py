"""Exception family of powergrasp.

Every error a user can cause carries the file, the field and a hint, so the
command line can print one clear line and pick a distinct exit code:

* :class:`InputError` (exit code 2): the input files or arguments are invalid.
* :class:`InfeasibleError` (exit code 3): the input is valid but the grasp
  problem it poses has no solution (a load no contact force can resist, no
  strictly feasible set of grasp forces, ...).
"""

from __future__ import annotations

__all__ = ["PowerGraspError", "InputError", "InfeasibleError"]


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
        parts = [p for p in (self.file, self.field) if p]
        text = ": ".join(parts + [self.message])
        if self.hint:
            text += f" ({self.hint})"
        return text


class InputError(PowerGraspError, ValueError):
    """Invalid input: a missing file, bad YAML, a field of the wrong shape, ..."""

    exit_code = 2


class InfeasibleError(PowerGraspError):
    """A valid grasp problem without solution (load not resistible, no feasible forces)."""

    exit_code = 3

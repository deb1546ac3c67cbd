"""Errors raised by elbowroom.

Every error a user can cause is an :class:`ElbowroomError`. Subclasses carry
the offending field, the value and what was expected, so that a caller (or the
command line) can print one clear line::

    robot.joints[2].mass: must be >= 0 [kg], got -1.0
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any


class ElbowroomError(Exception):
    """Root of every error elbowroom raises for bad input or an impossible request."""


class FieldError(ElbowroomError):
    """A named field has a value that is not allowed.

    Attributes:
        field: dotted path of the field (``robot.joints[2].mass``).
        value: the value that was given.
        expected: what the field accepts, phrased as a fix.
    """

    def __init__(self, field: str, value: Any, expected: str) -> None:
        self.field = field
        self.value = value
        self.expected = expected
        super().__init__(f"{field}: {expected}, got {_short(value)}")


class ModelError(FieldError):
    """A robot description (DH table, URDF, TOML ``[robot]`` table) is invalid."""


class InputError(FieldError):
    """An argument of a call (a joint vector, a pose, an option) is invalid."""


class UnknownNameError(ElbowroomError):
    """A name (robot, frame, profile, ...) is not one of the known ones."""

    def __init__(self, kind: str, name: str, known: Iterable[str]) -> None:
        self.kind = kind
        self.name = name
        self.known = tuple(known)
        shown = ", ".join(self.known[:40]) + (", ..." if len(self.known) > 40 else "")
        super().__init__(f"unknown {kind} {name!r}; known: {shown}")


class UnreachableError(ElbowroomError):
    """A Cartesian target has no solution within the robot's reach and joint limits."""


class MissingExtraError(ElbowroomError):
    """An optional dependency is not installed; the message names the extra."""

    def __init__(self, package: str, extra: str) -> None:
        self.package = package
        self.extra = extra
        super().__init__(
            f"{package} is not installed; install it with: pip install 'elbowroom[{extra}]'"
        )


def _short(value: Any, limit: int = 120) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."

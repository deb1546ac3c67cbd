"""A sweep case: one generated scenario, its family, robot, label and identity.

A case is a scenario table (the parsed form of a TOML file) plus what the sweep
needs to group and judge it. Its :attr:`Case.digest` is a hash of the table, so a
stored result can be matched to the exact scenario it came from.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from typing import Any, Literal

__all__ = ["Case", "Label", "canonical_json"]

#: ``avoidable``: success is completing the reference with no contact;
#: ``unavoidable``: success is a protective stop with no contact, then completion.
Label = Literal["avoidable", "unavoidable"]


def canonical_json(table: Any) -> str:
    """``table`` as JSON with sorted keys and no spaces (the input of :attr:`Case.digest`)."""
    return json.dumps(table, sort_keys=True, separators=(",", ":"), allow_nan=False)


@dataclass(frozen=True)
class Case:
    """One generated scenario of a sweep.

    Attributes:
        id: unique within its suite, e.g. ``approach-panda-0007``.
        family: the generator family (``approach``, ``crossing``, ...).
        robot: built-in robot name.
        label: avoidable or unavoidable (from the family).
        table: the scenario table (what ``elbowroom run`` reads from a TOML file).
        params: the family's drawn parameters, for the summary (speeds, latencies, ...).
    """

    id: str
    family: str
    robot: str
    label: Label
    table: dict[str, Any]
    params: dict[str, Any] = field(default_factory=dict)

    @property
    def digest(self) -> str:
        """SHA-256 of the canonical JSON of :attr:`table` (hex, 16 characters)."""
        return hashlib.sha256(canonical_json(self.table).encode()).hexdigest()[:16]

"""Seeded suites of generated cases: which families on which robots, and how many.

:func:`cases` gives a suite's cases for a seed. Case ``i`` is drawn from its own
generator, ``numpy.random.default_rng(SeedSequence([seed, i]))``, so it does not
depend on the other cases and the same ``(suite, n, seed)`` gives the same
tables, byte for byte. A draw that cannot be built
(:func:`~elbowroom.scenario.build_runs`: unreachable, starting in collision) or
that breaks the family's rules is drawn again from the same generator, at most
:data:`TRIES` times.

Suites:

- ``smoke``: every family on every robot once (28 cases), short motions (2-3 s);
- ``standard``: 300 cases, the mix :data:`STANDARD_MIX` (families x robots),
  interleaved so that any prefix is spread over the mix; ``n`` beyond it cycles.

:func:`case_toml` writes a case as the TOML file ``elbowroom run`` reads back.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import tomli_w

from elbowroom.errors import ElbowroomError, InputError, UnknownNameError
from elbowroom.sweep.case import Case
from elbowroom.sweep.families import FAMILIES, draw

__all__ = ["STANDARD_MIX", "SUITES", "TRIES", "Suite", "case_toml", "cases", "generate"]

#: Draws of one case before it is given up.
TRIES = 100

_ROBOT_ORDER = ("seed7", "panda", "iiwa14", "seed5")

#: The standard suite: cases per family on (seed7, panda, iiwa14, seed5); 300 in all.
STANDARD_MIX: dict[str, tuple[int, int, int, int]] = {
    "approach": (16, 16, 16, 12),
    "crossing": (12, 12, 12, 9),
    "pincer": (8, 8, 8, 6),
    "clutter": (12, 12, 12, 9),
    "reach_in": (12, 12, 12, 9),
    "sensed": (12, 12, 12, 9),
    "unavoidable": (8, 8, 8, 6),
}


@dataclass(frozen=True)
class Suite:
    """A named list of (family, robot) slots; ``short`` draws short motions."""

    name: str
    description: str
    slots: tuple[tuple[str, str], ...]
    short: bool = False


def _interleave(mix: dict[str, tuple[int, ...]]) -> tuple[tuple[str, str], ...]:
    """The slots of ``mix``, each group's members spread evenly over the whole list."""
    keyed = []
    for g, (family, counts) in enumerate(mix.items()):
        for r, count in enumerate(counts):
            for j in range(count):
                keyed.append(((j + 0.5) / count, g, r, (family, _ROBOT_ORDER[r])))
    return tuple(slot for *_, slot in sorted(keyed))


SUITES: dict[str, Suite] = {
    "smoke": Suite(
        "smoke",
        "every family on every robot once, short motions",
        tuple((f, r) for f in FAMILIES for r in _ROBOT_ORDER if r in FAMILIES[f].robots),
        short=True,
    ),
    "standard": Suite(
        "standard",
        "300 cases: the families x robots mix of STANDARD_MIX",
        _interleave(STANDARD_MIX),  # type: ignore[arg-type]
    ),
}


def _validate(table: dict[str, Any]) -> bool:
    from elbowroom.scenario import build_runs, parse_scenario

    try:
        build_runs(parse_scenario(table))
    except ElbowroomError:
        return False
    return True


def generate(
    family: str,
    robot: str,
    index: int,
    seed: int = 0,
    *,
    suite: str = "",
    short: bool = False,
) -> Case:
    """Case ``index`` of ``family`` on ``robot``, drawn from ``SeedSequence([seed, index])``.

    Raises:
        UnknownNameError: an unknown family or robot.
        ElbowroomError: no valid case in :data:`TRIES` draws (names the family).
    """
    fam = FAMILIES.get(family)
    if fam is None:
        raise UnknownNameError("family", family, FAMILIES)
    if robot not in fam.robots:
        raise UnknownNameError(f"robot of family {family!r}", robot, fam.robots)
    rng = np.random.default_rng(np.random.SeedSequence([seed, index]))
    case_id = f"{family}-{robot}-{index:04d}"
    for attempt in range(TRIES):
        got = draw(fam, robot, rng, short=short)
        if got is None:
            continue
        body, params = got
        table = {"name": case_id, **body}
        if not _validate(table):
            continue
        info = {"suite": suite, "seed": seed, "index": index, "draws": attempt + 1}
        return Case(case_id, family, robot, fam.label, table, {**info, **params})
    raise ElbowroomError(
        f"sweep family {family!r} on {robot}: no valid case in {TRIES} draws "
        f"(seed {seed}, case {index})"
    )


def cases(suite: str, n: int | None = None, seed: int = 0) -> list[Case]:
    """The cases of ``suite`` for ``seed``: its slots, or the first ``n`` (cycling the slots).

    Raises:
        UnknownNameError: an unknown suite.
        InputError: ``n < 1``.
    """
    s = SUITES.get(suite)
    if s is None:
        raise UnknownNameError("suite", suite, SUITES)
    if n is not None and n < 1:
        raise InputError("--n", n, "must be >= 1")
    count = len(s.slots) if n is None else n
    out = []
    for i in range(count):
        family, robot = s.slots[i % len(s.slots)]
        out.append(generate(family, robot, i, seed, suite=suite, short=s.short))
    return out


def case_toml(case: Case) -> str:
    """``case`` as a TOML document with a header naming its suite, seed, id and label."""
    p = case.params
    head = (
        f"# elbowroom sweep case {case.id}: suite {p.get('suite', '') or '-'}, "
        f"seed {p.get('seed', '-')}, family {case.family}, robot {case.robot}, "
        f"label {case.label}\n"
        f"# digest {case.digest}\n"
    )
    return head + tomli_w.dumps(case.table)

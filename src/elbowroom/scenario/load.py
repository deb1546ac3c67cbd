"""Loading a scenario: a built-in name or a TOML file, ``--set`` overrides, validation.

:func:`load_scenario` reads a built-in name (``elbowroom scenarios`` lists them)
or a path, applies ``--set``-style overrides (``key.path=value``, the value in
TOML syntax, or a bare word as a string) to the raw table, then validates.
Unknown keys are errors. Every error is an :class:`~elbowroom.errors.InputError`
whose message starts with the key path: ``obstacles[1].radius: must be > 0, got -0.1``.
Building what the scenario describes (robot, initial configuration, trajectory,
obstacles) is :func:`elbowroom.scenario.build.build_runs`; ``elbowroom
validate`` does both.
"""

from __future__ import annotations

import tomllib
from collections.abc import Iterable
from pathlib import Path

from elbowroom.errors import InputError, UnknownNameError
from elbowroom.scenario.build import build_runs
from elbowroom.scenario.keys import apply_overrides
from elbowroom.scenario.schema import Scenario, parse_scenario
from elbowroom.scenarios import builtin_scenarios, scenario_path

__all__ = ["builtin_scenarios", "load_scenario", "scenario_path"]


def load_scenario(
    name_or_path: str | Path,
    overrides: Iterable[str] = (),
    *,
    check: bool = True,
) -> Scenario:
    """A scenario by built-in name or file path, with ``key.path=value`` overrides, validated.

    With ``check`` every variant is also built (:func:`~elbowroom.scenario.build.build_runs`),
    so that an impossible scenario (unreachable initial pose, trajectory out of reach, arm
    starting in collision) is reported before anything is simulated.

    Raises:
        InputError: a bad key or value (the message names its key path), a file
            that is missing or not valid TOML, an impossible scenario.
        UnknownNameError: neither a built-in name nor an existing file.
    """
    text = str(name_or_path)
    path = Path(text)
    if not path.suffix and text in builtin_scenarios():
        path, source = scenario_path(text), f"builtin:{text}"
    elif path.is_file():
        source = str(path)
    elif path.suffix:
        raise InputError("scenario", text, "file not found")
    else:
        raise UnknownNameError("scenario", text, [*builtin_scenarios(), "<file>.toml"])
    try:
        doc = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise InputError(path.name, text, f"is not valid TOML ({exc})") from None
    doc.setdefault("name", path.stem)
    overrides = tuple(overrides)
    raw = apply_overrides(doc, overrides)
    scenario = parse_scenario(raw, base_dir=path.parent.resolve(), source=source)
    scenario._overrides = overrides
    if check:
        build_runs(scenario)
    return scenario

"""The built-in scenarios: TOML files shipped in this folder, by name.

``elbowroom scenarios`` lists them; :func:`elbowroom.scenario.load_scenario`
loads one by name. This module only finds the files (it sits below every
other module, so a report can show a built-in's text without the scenario
machinery).
"""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path

from elbowroom.errors import UnknownNameError

__all__ = ["builtin_scenarios", "builtin_text", "scenario_path"]


def builtin_scenarios() -> dict[str, str]:
    """Built-in scenario names and their one-line descriptions."""
    out = {}
    folder = resources.files("elbowroom") / "scenarios"
    for entry in sorted(folder.iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".toml"):
            doc = tomllib.loads(entry.read_text())
            out[entry.name[:-5]] = str(doc.get("description", "")).strip().splitlines()[0:1]
    return {k: (v[0] if v else "") for k, v in out.items()}


def scenario_path(name: str) -> Path:
    """Path of the built-in scenario ``name``."""
    path = Path(str(resources.files("elbowroom") / "scenarios" / f"{name}.toml"))
    if not path.is_file():
        raise UnknownNameError("scenario", name, builtin_scenarios())
    return path


def builtin_text(source: str) -> str | None:
    """The text of the built-in scenario a run's ``source`` names (``builtin:NAME``);
    None for any other source or an unknown name (no path is ever followed)."""
    if not source.startswith("builtin:"):
        return None
    try:
        return scenario_path(source.split(":", 1)[1]).read_text(encoding="utf-8")
    except UnknownNameError:
        return None

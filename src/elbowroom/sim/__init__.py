"""Simulation: plants (MuJoCo, ideal), the fixed-rate loop and its log, metrics, writers.

- :mod:`~elbowroom.sim.plant`: the plant interface, realism options (:class:`Friction`,
  :class:`Payload`); :mod:`~elbowroom.sim.plants`: the plants by name (:data:`PLANTS`),
  :func:`make_plant`;
- :mod:`~elbowroom.sim.ideal` / :mod:`~elbowroom.sim.mjplant`: the two plants;
  :mod:`~elbowroom.sim.mjscene`: obstacles as MuJoCo mocap bodies;
- :mod:`~elbowroom.sim.loop`: :func:`simulate` (noise, delay, camera), :mod:`~elbowroom.sim.log`: :class:`SimLog`;
- :mod:`~elbowroom.sim.metrics`: :func:`compute_metrics` (SPEC §8), :mod:`~elbowroom.sim.output`: writers.

Scenario files and runs are :mod:`elbowroom.scenario`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from elbowroom.lazy import lazy_names

if TYPE_CHECKING:
    from elbowroom.sim.ideal import IdealPlant
    from elbowroom.sim.log import SimLog
    from elbowroom.sim.loop import LoopOptions, simulate
    from elbowroom.sim.metrics import compute_metrics
    from elbowroom.sim.mjplant import MujocoPlant
    from elbowroom.sim.output import write_csv, write_metrics, write_npz
    from elbowroom.sim.plant import (
        Contact,
        Friction,
        Payload,
        Plant,
        SimulationError,
        VelocityCommand,
    )
    from elbowroom.sim.plants import PLANTS, make_plant

_HOME = {
    "Contact": "elbowroom.sim.plant",
    "Friction": "elbowroom.sim.plant",
    "IdealPlant": "elbowroom.sim.ideal",
    "LoopOptions": "elbowroom.sim.loop",
    "MujocoPlant": "elbowroom.sim.mjplant",
    "PLANTS": "elbowroom.sim.plants",
    "Payload": "elbowroom.sim.plant",
    "Plant": "elbowroom.sim.plant",
    "SimLog": "elbowroom.sim.log",
    "SimulationError": "elbowroom.sim.plant",
    "VelocityCommand": "elbowroom.sim.plant",
    "compute_metrics": "elbowroom.sim.metrics",
    "make_plant": "elbowroom.sim.plants",
    "simulate": "elbowroom.sim.loop",
    "write_csv": "elbowroom.sim.output",
    "write_metrics": "elbowroom.sim.output",
    "write_npz": "elbowroom.sim.output",
}

__all__ = [
    "PLANTS",
    "Contact",
    "Friction",
    "IdealPlant",
    "LoopOptions",
    "MujocoPlant",
    "Payload",
    "Plant",
    "SimLog",
    "SimulationError",
    "VelocityCommand",
    "compute_metrics",
    "make_plant",
    "simulate",
    "write_csv",
    "write_metrics",
    "write_npz",
]

__getattr__, __dir__ = lazy_names(__name__, _HOME)

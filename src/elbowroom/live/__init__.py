"""Online use: the controller at a fixed wall-clock period against a robot.

- :mod:`~elbowroom.live.interface`: what a robot is to the runner
  (:class:`RobotInterface`: ``read_state``, ``send``, ``close``) and where goals go
  (:class:`GoalSink`);
- :mod:`~elbowroom.live.runner`: :class:`Runner`, the period loop, its deadline
  measurements and the robot's hold on missed deadlines or a lost state;
- :mod:`~elbowroom.live.messages`: the wire format (ZeroMQ multipart frames);
- :mod:`~elbowroom.live.link`: the robot over ZeroMQ (``pyzmq``, the ``online`` extra);
- :mod:`~elbowroom.live.emulator`: the emulated robot, a plant advanced in wall-clock
  time in its own process;
- :mod:`~elbowroom.live.streams`: obstacles, point clouds and goals arriving while the
  robot moves (over ZeroMQ, or replayed from a file);
- :mod:`~elbowroom.live.session`: ``elbowroom live`` from Python: a scenario run live,
  its run folder written.

docs/online.md describes the link and how to write the adapter for a real arm.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from elbowroom.lazy import lazy_names

if TYPE_CHECKING:
    from elbowroom.live.clock import WallClock
    from elbowroom.live.interface import (
        Feedback,
        Goal,
        GoalSink,
        RecordingGoalSink,
        RobotCommand,
        RobotInterface,
        RobotState,
    )
    from elbowroom.live.runner import LiveResult, RobotLostError, Runner, RunnerOptions

_HOME = {
    "Feedback": "elbowroom.live.interface",
    "Goal": "elbowroom.live.interface",
    "GoalSink": "elbowroom.live.interface",
    "LiveResult": "elbowroom.live.runner",
    "RecordingGoalSink": "elbowroom.live.interface",
    "RobotCommand": "elbowroom.live.interface",
    "RobotInterface": "elbowroom.live.interface",
    "RobotLostError": "elbowroom.live.runner",
    "RobotState": "elbowroom.live.interface",
    "Runner": "elbowroom.live.runner",
    "RunnerOptions": "elbowroom.live.runner",
    "WallClock": "elbowroom.live.clock",
}

__all__ = [
    "Feedback",
    "Goal",
    "GoalSink",
    "LiveResult",
    "RecordingGoalSink",
    "RobotCommand",
    "RobotInterface",
    "RobotLostError",
    "RobotState",
    "Runner",
    "RunnerOptions",
    "WallClock",
]

__getattr__, __dir__ = lazy_names(__name__, _HOME)

"""The emergency state (SPEC §6).

Enters when any ``d_j <= d_lim``: the trajectory's speed override ramps the
reference to a stop, the task gains ramp to ``gain_scale`` (both over
``stop_time``), and the controller adds the repulsive torque in joint space
(without its null-space part) so the arm yields. Leaves once every ``d_j > d_lim + hysteresis`` has held for
``hold_time``: the reference ramps back to speed and resumes where it stopped,
so the task still completes.
"""

from __future__ import annotations

from elbowroom.control.config import Emergency
from elbowroom.trajectory.override import SpeedOverride


class EmergencyState:
    """The state machine; :meth:`update` once per period."""

    def __init__(self, params: Emergency, d_lim: float, override: SpeedOverride) -> None:
        self.params = params
        self.d_lim = float(d_lim)
        self.override = override
        self.reset()

    def reset(self) -> None:
        """Back to normal: not active, full gains."""
        self.active = False
        self.gain = 1.0
        self._clear_for = 0.0
        self.entries = 0

    def update(self, d_min: float, dt: float) -> None:
        """Advance by one period given the smallest obstacle distance ``d_min`` [m]."""
        p = self.params
        if not p.enabled:
            return
        if not self.active:
            if d_min <= self.d_lim:
                self.active = True
                self.entries += 1
                self._clear_for = 0.0
                self.override.stop()
        elif d_min > self.d_lim + p.hysteresis:
            self._clear_for += dt
            if self._clear_for >= p.hold_time:
                self.active = False
                self.override.resume()
        else:
            self._clear_for = 0.0
        target = p.gain_scale if self.active else 1.0
        rate = (1.0 - p.gain_scale) * dt / p.stop_time
        if self.gain < target:
            self.gain = min(target, self.gain + rate)
        elif self.gain > target:
            self.gain = max(target, self.gain - rate)

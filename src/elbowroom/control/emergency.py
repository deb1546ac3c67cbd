"""The emergency state (SPEC §6).

Enters when any ``d_j <= d_lim``: the trajectory's speed override ramps the
reference to a stop, the task gains ramp to ``gain_scale`` (both over
``stop_time``), and the controller adds the repulsive torque in joint space
(without its null-space part) so the arm yields. Leaves once every ``d_j > d_lim + hysteresis`` has held for
``hold_time``: the reference ramps back to speed and resumes where it stopped,
so the task still completes.

With speed-and-separation monitoring (``emergency.ssm``, the default; SPEC §9) the
controller calls :meth:`EmergencyState.update_ssm` instead: entry when any obstacle is
within its closing-speed-dependent stop distance, and exit only once every obstacle is
clear and not closing for ``hold_time`` *and* the reference's next ``resume_horizon``
seconds are clear of the obstacles' predicted motion
(:class:`~elbowroom.control.ssm.ResumeCheck`): the arm waits instead of resuming into
an obstacle that is still in its path. :meth:`EmergencyState.limit_speed` caps the
reference speed outside the emergency (degraded sensing), :meth:`EmergencyState.force`
holds the stop while a condition lasts (sensor silent).
"""

from __future__ import annotations

from collections.abc import Callable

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
        self.speed_cap = 1.0
        self.forced = False
        self.just_left = False
        self.yield_w = 0.0

    def _enter(self) -> None:
        self.active = True
        self.entries += 1
        self._clear_for = 0.0
        self.override.stop()

    def _leave(self) -> None:
        self.just_left = True
        self.active = False
        self.override.set_target(self.speed_cap)

    def limit_speed(self, cap: float) -> None:
        """Cap the reference speed factor at ``cap`` in (0, 1] outside the emergency
        (1: the planned speed); the ramp is the emergency's."""
        if cap != self.speed_cap:
            self.speed_cap = cap
            if not self.active:
                self.override.set_target(cap)

    def force(self, on: bool) -> None:
        """While ``on``, be in the emergency (entered now if not yet) and do not leave."""
        self.forced = on
        if on and not self.active and self.params.enabled:
            self._enter()

    def update(self, d_min: float, dt: float) -> None:
        """Advance by one period given the smallest obstacle distance ``d_min`` [m]."""
        p = self.params
        if not p.enabled:
            return
        if not self.active:
            if d_min <= self.d_lim:
                self._enter()
        elif d_min > self.d_lim + p.hysteresis and not self.forced:
            self._clear_for += dt
            if self._clear_for >= p.hold_time:
                self._leave()
        else:
            self._clear_for = 0.0
        self._ramp_gain(dt)

    def update_ssm(self, code: int, dt: float, path_clear: Callable[[], bool | None]) -> None:
        """Advance by one period given the monitoring's result ``code`` (bits
        :data:`~elbowroom.control.ssm.ENTER`, :data:`~elbowroom.control.ssm.CLEAR`);
        ``path_clear()`` advances the resume check (True: clear, False: not, None: in
        progress), called only once every obstacle has been clear for ``hold_time``."""
        p = self.params
        if not p.enabled:
            return
        if not self.active:
            if code & 1:
                self._enter()
        elif code & 2 and not self.forced:
            self._clear_for += dt
            if self._clear_for >= p.hold_time:
                verdict = path_clear()
                if verdict:
                    self._leave()
                elif verdict is False:
                    self._clear_for = 0.0
        else:
            self._clear_for = 0.0
        self._ramp_gain(dt)

    @property
    def yield_weight(self) -> float:
        """Weight in [0, 1] of the emergency's joint-space repulsion: 1 while active. With
        ``rejoin_time > 0`` it ends with the state: the reference then starts from where
        the arm yielded to, so the task loop's pull that balanced the yield ends with it.
        Without a rejoin it fades out with the gain ramp (0 once the gains are back), so
        the yield does not vanish in one period and leave the task loop's pull on the arm
        unbalanced, which would drive it straight back toward the obstacle."""
        if self.active:
            return 1.0
        g = self.params.gain_scale
        if self.params.rejoin_time > 0.0:
            return 0.0
        if g >= 1.0 or self.gain >= 1.0:
            return 0.0
        return (1.0 - self.gain) / (1.0 - g)

    def _ramp_gain(self, dt: float) -> None:
        p = self.params
        target = p.gain_scale if self.active else 1.0
        rate = (1.0 - p.gain_scale) * dt / p.stop_time
        if self.gain < target:
            self.gain = min(target, self.gain + rate)
        elif self.gain > target:
            self.gain = max(target, self.gain - rate)
        self.yield_w = self.yield_weight

"""How the simulated clock advances against the wall clock (no rclpy): paced, or in lockstep with the graph.

Paced (``real_time_factor`` > 0): each period starts when the wall clock says so; a live reference topic whose
message for the previous period has not arrived then is a late period, counted per topic (the 100 Hz deadline of a
node that falls behind, never dropped silently). In lockstep (``real_time_factor`` <= 0): the period waits for every
live reference topic (sim/lockstep.py); while none is live (nobody flying) it is paced at ``idle_real_time_factor``
instead, so a hovering simulator does not burn both cores and every node's /clock callback.
"""
from __future__ import annotations

import time
from typing import Callable

from cinecopter_ros.sim.lockstep import Lockstep


class Pacing:
    def __init__(self, real_time_factor: float, idle_real_time_factor: float, period: float, lockstep: Lockstep,
                 wall: Callable[[], float] = time.monotonic, sleep: Callable[[float], None] = time.sleep):
        self.rtf, self.idle_rtf, self.period, self.lockstep = float(real_time_factor), float(idle_real_time_factor), \
            float(period), lockstep
        self.wall, self.sleep = wall, sleep
        self.late_periods: dict[str, int] = {}
        self._base: tuple[float, float] | None = None  # (wall, sim) the paced schedule counts from
        self._idle: bool | None = None

    def before_step(self, now: float) -> list[str]:
        """Block until the period that starts at ``now`` (sim s) may be computed; return the topics the lockstep
        stopped waiting for (silent for its ``max_wait``), to be said."""
        idle = self.rtf <= 0 < self.idle_rtf and not self.lockstep.live(now)
        if self.rtf <= 0 and not idle:
            self._idle = False
            return self.lockstep.wait(now)
        if idle != self._idle or self._base is None:
            self._base, self._idle = (self.wall(), now), idle  # a new schedule from here: no catching up
        rtf = self.rtf if self.rtf > 0 else self.idle_rtf
        wall0, sim0 = self._base
        delay = wall0 + (now + self.period - sim0) / rtf - self.wall()
        if delay > 0:
            self.sleep(delay)
        if not idle:
            for topic in self.lockstep.behind(now):
                self.late_periods[topic] = self.late_periods.get(topic, 0) + 1
        return []

"""Lockstep of the simulated clock with the reference publishers (no rclpy).

When the real-time factor is unbounded, the clock advances by one period only after every reference topic that
published during the last ``window`` seconds of simulation time has delivered its message for the previous period
(stamp >= now - period: the message computed for the previous step may still be in flight for this one, which
pipelines the graph instead of serialising every node on every step), waiting at most ``max_wait`` seconds of wall
time. A topic silent for ``max_wait`` of wall time (since its last message, not since the wait began: a node that
dies between its two topics' messages must not cost two waits) is dropped from the set (it re-joins with its next
message), so a dead node slows the graph by at most one wait, and the failsafes of the autopilot take over.
"""
from __future__ import annotations

import threading
import time


class Lockstep:
    def __init__(self, window: float = 0.5, max_wait: float = 1.0, period: float = 0.01, depth: int = 1):
        if depth < 1:
            raise ValueError(f"lockstep depth must be >= 1 period, got {depth}")
        self.window, self.max_wait, self.period, self.depth = window, max_wait, period, int(depth)
        self.cond = threading.Condition()
        self.last_stamp: dict[str, float] = {}  # topic -> stamp (sim s) of its newest message
        self.last_wall: dict[str, float] = {}  # topic -> when it delivered last (monotonic wall s)
        self.dropped: set[str] = set()
        self.waiting_at: float | None = None  # the `now` a wait is blocked on
        self.released = False  # set by release(): no wait blocks any more (the node is shutting down)

    def delivered(self, topic: str, stamp: float) -> None:
        with self.cond:
            self.last_stamp[topic] = max(stamp, self.last_stamp.get(topic, float("-inf")))
            self.last_wall[topic] = time.monotonic()
            self.dropped.discard(topic)
            # wake the waiting loop only when this delivery completes its set: one thread hand-off per step
            if self.waiting_at is not None and not self._waiting_for(self.waiting_at):
                self.cond.notify_all()

    def _waiting_for(self, now: float) -> list[str]:
        return [topic for topic, stamp in self.last_stamp.items()
                if topic not in self.dropped and now - self.window <= stamp < now - self.depth * self.period - 1e-9]

    def release(self) -> None:
        """End the wait under way and every later one at once: at shutdown, the other nodes stopped first, the loop
        waited up to ``max_wait`` for references that would never come (0.5-0.9 s of every `fly`'s teardown)."""
        with self.cond:
            self.released = True
            self.cond.notify_all()

    def live(self, now: float) -> list[str]:
        """Topics that published during the last ``window`` of simulation time and were not dropped."""
        with self.cond:
            return [topic for topic, stamp in self.last_stamp.items()
                    if topic not in self.dropped and stamp >= now - self.window]

    def behind(self, now: float) -> list[str]:
        """Live topics whose message for ``now`` has not arrived (paced, the step goes on without it: a late period)."""
        with self.cond:
            return self._waiting_for(now)

    def wait(self, now: float) -> list[str]:
        """Block until every live topic delivered for ``now``; return the topics dropped by this wait."""
        dropped: list[str] = []
        with self.cond:
            try:
                self.waiting_at = now
                while True:
                    missing = self._waiting_for(now)
                    if not missing or self.released:
                        return dropped
                    wall = time.monotonic()
                    silent = [t for t in missing if wall - self.last_wall[t] >= self.max_wait]
                    if silent:
                        self.dropped.update(silent)
                        dropped += silent
                        continue
                    self.cond.wait(min(self.last_wall[t] for t in missing) + self.max_wait - wall)
            finally:
                self.waiting_at = None

"""Playback core, free of rclpy: which messages, and when.

Bag time t (the messages' ``log_time``) maps to wall time  w = w0 + (t - t0) / rate, with
t0 = bag start + start offset and w0 the wall time playback (or each loop pass) begins. A message is
published when its wall time comes, never earlier; a player that falls behind publishes at once and
keeps the schedule's origin, so gaps recover instead of drifting. ``/clock`` ticks (when asked for)
carry the bag time of their wall instant, at ``clock_hz`` in wall time.
"""

from __future__ import annotations

import itertools
import os
import queue
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator

from mcap.exceptions import McapError
from mcap.reader import SeekingReader

from . import qos as qosmod
from .errors import BagError, InvalidBagError
from .info import BagInfo, read_info


@dataclass
class PlayOptions:
    rate: float = 1.0
    start_offset: float = 0.0      # seconds after the bag's first message
    loop: bool = False
    topics: list | None = None      # None or empty: every topic
    clock_hz: float = 0.0           # > 0: publish /clock with the bag time at this wall rate
    delay: float = 0.0              # seconds to wait before the first message (discovery)

    def validate(self) -> None:
        if not (self.rate > 0) or self.rate != self.rate or self.rate == float("inf"):
            raise ValueError(f"rate: {self.rate!r}: must be a finite number > 0")
        if not (self.start_offset >= 0):
            raise ValueError(f"start_offset: {self.start_offset!r}: must be >= 0 seconds")
        if not (self.clock_hz >= 0) or self.clock_hz == float("inf"):
            raise ValueError(f"clock_hz: {self.clock_hz!r}: must be >= 0")
        if not (self.delay >= 0):
            raise ValueError(f"delay: {self.delay!r}: must be >= 0 seconds")
        for t in self.topics or []:
            if not isinstance(t, str) or not t.startswith("/"):
                raise ValueError(f"topics: {t!r}: expected an absolute topic name")


@dataclass
class PlayTopic:
    name: str
    type: str
    qos: dict        # the profile to offer (rosbag2's adaptation of the recorded offers)
    count: int


@dataclass
class PlayReport:
    published: dict = field(default_factory=dict)
    clock_ticks: int = 0
    passes: int = 0
    max_lateness_s: float = 0.0
    stopped: bool = False


class PlaybackBag:
    """A finalized bag opened for playback: its topics (with QoS to offer) and time-ordered messages."""

    def __init__(self, path: str | os.PathLike, topics: list | None = None):
        self.path = Path(path)
        self.info: BagInfo = read_info(self.path)
        wanted = set(topics or [])
        missing = wanted - {t.name for t in self.info.topics}
        if missing:
            raise BagError(f"{self.path}: topics not in the bag: {', '.join(sorted(missing))}")
        self.topics: dict[str, PlayTopic] = {}
        for t in self.info.topics:
            if wanted and t.name not in wanted:
                continue
            if t.name in self.topics:
                continue  # a second channel of the same topic plays through the first's publisher
            self.topics[t.name] = PlayTopic(t.name, t.type, qosmod.offer_for_playback(t.offered_qos_profiles),
                                            t.count)

    @property
    def start_ns(self) -> int:
        return self.info.start_ns

    @property
    def end_ns(self) -> int:
        return self.info.end_ns

    def messages(self, start_ns: int | None = None,
                 topics: list | None = None) -> Iterator[tuple[str, int, bytes]]:
        """(topic, log_time ns, serialized data) in log-time order from ``start_ns``."""
        names = list(topics if topics is not None else self.topics)
        if not names:
            return
        try:
            with open(self.path, "rb") as f:
                reader = SeekingReader(f)
                for _schema, channel, message in reader.iter_messages(
                        topics=names, start_time=start_ns, log_time_order=True):
                    yield channel.topic, message.log_time, message.data
        except (McapError, ValueError, EOFError) as exc:
            raise InvalidBagError(f"{self.path}: corrupt data while playing ({type(exc).__name__}: {exc}); "
                                  f"try 'cinecopter bag recover'") from None


class ReadAhead:
    """Iterate ``items`` from a reader thread, up to ``maxsize`` ahead: reading and decompressing a
    chunk then overlaps the waits between messages instead of delaying the message that follows it.
    The thread starts at construction, so the first chunk is being read before playback's clock starts."""

    _DONE = object()

    def __init__(self, items: Iterator, maxsize: int = 20000):
        self._q: queue.Queue = queue.Queue(maxsize)
        self._cancel = threading.Event()
        self._items = items
        self._thread = threading.Thread(target=self._work, name="bag-read-ahead", daemon=True)
        self._thread.start()

    def _put(self, item) -> bool:
        while not self._cancel.is_set():
            try:
                self._q.put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def _work(self) -> None:
        try:
            for item in self._items:
                if not self._put(item):
                    return
            self._put(self._DONE)
        except BaseException as exc:  # noqa: BLE001 - handed to the consumer and raised there
            self._put(exc)

    def __iter__(self) -> "ReadAhead":
        return self

    def __next__(self):
        item = self._q.get()
        if item is self._DONE:
            self._q.put(item)  # stay exhausted
            raise StopIteration
        if isinstance(item, BaseException):
            raise item
        return item

    def prefill(self, n: int, timeout: float = 1.0) -> None:
        """Wait until ``n`` items are buffered (or the reader is done, or ``timeout``), so the start of
        playback does not race the reader for the first chunks."""
        end = time.monotonic() + timeout
        while self._q.qsize() < n and self._thread.is_alive() and time.monotonic() < end:
            time.sleep(0.002)

    def close(self) -> None:
        self._cancel.set()


def wall_time(t_ns: int, t0_ns: int, w0: float, rate: float) -> float:
    """Wall instant (s) of bag time ``t_ns`` in a pass that maps bag time t0 to wall time w0."""
    return w0 + (t_ns - t0_ns) / 1e9 / rate


def bag_time(w: float, t0_ns: int, w0: float, rate: float) -> int:
    """Bag time (ns) at wall instant ``w``: the inverse of ``wall_time``."""
    return t0_ns + int(round((w - w0) * rate * 1e9))


def play(bag: PlaybackBag, options: PlayOptions, publish: Callable[[str, bytes], None],
         publish_clock: Callable[[int], None] | None = None, stop: threading.Event | None = None,
         topics: list | None = None, now: Callable[[], float] = time.monotonic) -> PlayReport:
    """Publish the bag's messages on schedule through ``publish(topic, data)``.

    ``topics`` restricts to topics that have publishers (default: all the bag's selected topics).
    Returns when the bag ends (unless ``loop``) or ``stop`` is set.
    """
    options.validate()
    stop = stop or threading.Event()
    report = PlayReport(published={t: 0 for t in (topics if topics is not None else bag.topics)})
    t0 = bag.start_ns + int(round(options.start_offset * 1e9))
    if options.delay and stop.wait(options.delay):
        report.stopped = True
        return report
    period = 1.0 / options.clock_hz if options.clock_hz > 0 and publish_clock else None

    def wait_until(w: float) -> bool:
        delta = w - now()
        return delta <= 0 or not stop.wait(delta)

    # The reader thread must not hold the interpreter for the default 5 ms when a message is due.
    switch = sys.getswitchinterval()
    sys.setswitchinterval(min(switch, 0.0005))
    try:
        return _play_passes(bag, options, publish, publish_clock, stop, report, t0, period, wait_until, now)
    finally:
        sys.setswitchinterval(switch)


def _play_passes(bag, options, publish, publish_clock, stop, report, t0, period, wait_until, now):
    while True:
        messages = ReadAhead(bag.messages(t0, list(report.published)))
        try:
            messages.prefill(5000)
            first = next(messages, None)
            if first is None:
                return report
            done = _play_pass(first, messages, options, publish, publish_clock, report, t0, period,
                              wait_until, now)
        finally:
            messages.close()
        if not done:
            report.stopped = True
            return report
        if period is not None:
            publish_clock(bag.end_ns)  # the pass ends at the bag's last instant
            report.clock_ticks += 1
        if not options.loop or stop.is_set():
            return report


def _play_pass(first, rest, options, publish, publish_clock, report, t0, period, wait_until, now) -> bool:
    """One pass over the bag; False if stopped."""
    report.passes += 1
    w0 = now()
    next_tick = w0
    for topic, t_ns, data in itertools.chain([first], rest):
        due = wall_time(t_ns, t0, w0, options.rate)
        while period is not None and next_tick <= due:
            if not wait_until(next_tick):
                return False
            publish_clock(bag_time(next_tick, t0, w0, options.rate))
            report.clock_ticks += 1
            next_tick += period
        if not wait_until(due):
            return False
        lateness = now() - due
        if lateness > report.max_lateness_s:
            report.max_lateness_s = lateness
        publish(topic, data)
        report.published[topic] += 1
    return True

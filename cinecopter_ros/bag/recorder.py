"""Recording core, free of rclpy: which topics to record, one channel per topic, what to do when a
topic changes type or the disk fills up. The ROS node (``cinecopter_ros.nodes.recorder_node``) feeds it
what the graph offers and the serialized messages it receives.

Type change (documented choice): a topic keeps the type it was first recorded with. If it is later
offered with another type, the recorder warns once (naming topic, old and new type) and refuses the
new type's messages, counting them in ``refused``. One type per topic keeps the bag playable by
``ros2 bag play`` and our player, which create one publisher per topic name.

Full disk: the writer raises DiskFullError once; the recorder stops accepting messages (``failed`` is
set, the error says how many messages the file keeps) and the file ends at its last flush, readable by
the linear reader and by ``recover``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Callable, Iterable

from .errors import BagWriteError, TopicTypeChangedError
from .schema import UnknownMessageTypeError, normalize_type
from .writer import BagWriter


def is_hidden(topic: str) -> bool:
    """ROS hidden names: a token starting with '_' (action and service-introspection internals)."""
    return any(tok.startswith("_") for tok in topic.split("/") if tok)


class TopicSelector:
    """Which topics to record: all (default), an explicit list and/or a regex, minus an exclude regex.

    Regexes must match the whole topic name (as rosbag2's ``--regex``). Hidden topics are left out
    unless ``include_hidden``.
    """

    def __init__(self, topics: Iterable[str] = (), regex: str | None = None, exclude: str | None = None,
                 include_hidden: bool = False):
        self.topics = set()
        for t in topics:
            if not isinstance(t, str) or not t.startswith("/") or len(t) < 2:
                raise ValueError(f"topics: {t!r}: expected an absolute topic name like /drone/odom")
            self.topics.add(t)
        self.regex = self._compile(regex, "regex")
        self.exclude = self._compile(exclude, "exclude")
        self.include_hidden = include_hidden

    @staticmethod
    def _compile(pattern: str | None, what: str):
        if not pattern:
            return None
        try:
            return re.compile(pattern)
        except re.error as exc:
            raise ValueError(f"{what}: {pattern!r}: invalid regular expression: {exc}") from None

    @property
    def all_topics(self) -> bool:
        return not self.topics and self.regex is None

    def matches(self, topic: str) -> bool:
        if self.exclude is not None and self.exclude.fullmatch(topic):
            return False
        if topic in self.topics:
            return True  # an explicitly named topic is recorded even if hidden
        if is_hidden(topic) and not self.include_hidden:
            return False
        if self.all_topics:
            return True
        return self.regex is not None and self.regex.fullmatch(topic) is not None


@dataclass
class RecorderStats:
    messages: int = 0
    topics: dict = field(default_factory=dict)
    refused: dict = field(default_factory=dict)
    skipped_topics: dict = field(default_factory=dict)  # topic -> reason


class Recorder:
    """Selects topics, opens channels, writes messages and handles type changes and write failures."""

    def __init__(self, writer: BagWriter, selector: TopicSelector | None = None,
                 warn: Callable[[str], None] = lambda msg: None, info: Callable[[str], None] = lambda msg: None):
        self.writer = writer
        self.selector = selector or TopicSelector()
        self.warn = warn
        self.info = info
        self.stats = RecorderStats()
        self.failed: BagWriteError | None = None
        self._types: dict[str, str] = {}
        self._warned: set[tuple[str, str]] = set()

    def wants(self, topic: str) -> bool:
        return self.selector.matches(topic)

    def offer(self, topic: str, msgtype: str, offered_qos_profiles: list[dict] | None = None,
              type_hash: str | None = None) -> int | None:
        """The graph offers ``topic`` with ``msgtype``: returns the channel to record into, or None
        (not selected, type changed, type not installed, recording failed)."""
        if self.failed or not self.wants(topic):
            return None
        try:
            norm = normalize_type(msgtype)
        except UnknownMessageTypeError as exc:
            return self.skip(topic, msgtype, str(exc))
        known = self._types.get(topic)
        if known is not None and known != norm:
            return self.skip(topic, norm, str(TopicTypeChangedError(
                f"topic {topic}: recorded as {known}, now offered as {norm}; messages of the new type "
                f"are refused (one type per topic)")))
        try:
            channel = self.writer.add_topic(topic, norm, offered_qos_profiles=offered_qos_profiles,
                                            type_hash=type_hash)
        except UnknownMessageTypeError as exc:
            return self.skip(topic, norm, f"topic {topic}: not recorded: {exc}")
        except BagWriteError as exc:
            self._fail(exc)
            return None
        self._types[topic] = norm
        self.stats.topics.setdefault(topic, 0)
        return channel

    def refuse(self, topic: str, n: int = 1) -> None:
        """Count messages that arrived for a refused (type-changed) topic."""
        self.stats.refused[topic] = self.stats.refused.get(topic, 0) + n

    def record(self, channel: int, topic: str, data: bytes, log_time: int, publish_time: int | None = None,
               sequence: int | None = None) -> bool:
        """Write one message; False once recording has failed (the error is in ``failed``).
        Without a publisher's ``sequence`` the recorder numbers each topic's messages from 1."""
        if self.failed:
            return False
        n = self.stats.topics[topic] + 1
        try:
            self.writer.write(channel, data, log_time, publish_time, n if sequence is None else sequence)
        except BagWriteError as exc:
            self._fail(exc)
            return False
        self.stats.messages += 1
        self.stats.topics[topic] = n
        if n == 1:
            # subscribed is not receiving: DDS matches a late-joining reader 0.01-2.6 s after it subscribes
            self.info(f"receiving {topic}")
        return True

    def tick(self) -> None:
        """Periodic call (timer): flush on schedule when messages are rare."""
        if self.failed:
            return
        try:
            self.writer.maybe_flush()
        except BagWriteError as exc:
            self._fail(exc)

    def flush(self) -> None:
        """Flush now (e.g. before a planned stop of a producer)."""
        if self.failed:
            return
        try:
            self.writer.flush()
        except BagWriteError as exc:
            self._fail(exc)

    def close(self) -> None:
        try:
            self.writer.close()
        except BagWriteError as exc:
            self._fail(exc)

    def skip(self, topic: str, msgtype: str, reason: str) -> None:
        """Leave a topic out (warned once per topic and type); returns None like a refused ``offer``."""
        self.stats.skipped_topics[topic] = reason
        if (topic, msgtype) not in self._warned:
            self._warned.add((topic, msgtype))
            self.warn(reason)
        return None

    def _fail(self, exc: BagWriteError) -> None:
        if self.failed is None:
            self.failed = exc
            self.warn(str(exc))

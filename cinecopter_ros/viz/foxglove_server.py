"""The live graph served to Foxglove over its WebSocket protocol, on the official Foxglove SDK (no rclpy here).

Each ROS topic becomes one SDK channel: schema encoding ``ros2msg`` with the full definition rosbag2 writes into
MCAP (``bag/schema.py``), message encoding ``cdr``, the serialized bytes forwarded untouched. The node
(``nodes/foxglove_bridge.py``) feeds it what the graph offers and the raw messages it receives.

Why a queue and a sender thread: the DDS callbacks must never wait on the server, whatever a client does. A callback
only appends to a bounded FIFO (the oldest frame is dropped and counted when it is full); one thread hands the frames
to the SDK every ``SEND_PERIOD``, which keeps a bounded backlog per client (``message_backlog_size``: the oldest frame is dropped for a
slow client, a client too slow even for control messages is disconnected). Clients subscribe and unsubscribe freely:
``wanted()`` names the topics at least one client listens to, so the bridge node holds ROS subscriptions for those
only, and a forwarder queues nothing while no client listens (the recorder feeds every topic it records).

Latched topics (transient-local: the plan, its markers, the path): a forwarder made with ``latched=True`` keeps the
last frame and queues it again when a client subscribes, since the subscription that received it may be older than
the client (the recorder's). The SDK sends a frame to every client subscribed to its channel, so a client already
listening gets that frame twice; for a latched topic that is the same state again.
"""
from __future__ import annotations

import errno
import logging
import socket
import threading
from collections import deque
from dataclasses import dataclass, field
from typing import Callable

from cinecopter_ros.bag.schema import SCHEMA_ENCODING, full_definition, normalize_type

MESSAGE_ENCODING = "cdr"
DEFAULT_PORT = 8765  # foxglove_bridge's
DEFAULT_HOST = "127.0.0.1"
#: s between the sender thread's passes over the frame queue: what a viewer waits at most, besides the network
SEND_PERIOD = 0.01

log = logging.getLogger("cinecopter.foxglove")


class PortInUseError(OSError):
    """The server cannot listen on the requested address (port taken, host not local...)."""


def check_port(host: str, port: int) -> None:
    """Raise PortInUseError when ``host:port`` cannot be listened on, before anything else starts."""
    if not 0 <= port <= 65535:
        raise PortInUseError(f"--foxglove port {port}: expected 0..65535")
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        # as servers bind: a port left in TIME_WAIT by a previous run is free
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError as exc:
            reason = "already in use" if exc.errno == errno.EADDRINUSE else exc.strerror
            raise PortInUseError(f"Foxglove server: cannot listen on {host}:{port}: {reason} "
                                 f"(another foxglove_bridge or 'cinecopter graph up --foxglove'? "
                                 f"choose another port: --foxglove PORT)") from None


@dataclass
class TopicStats:
    forwarded: int = 0
    dropped: int = 0


class FrameQueue:
    """Bounded FIFO from the DDS callbacks to the sender thread: ``put`` never blocks; when full, the oldest frame
    makes room and is counted against its topic."""

    def __init__(self, maxlen: int):
        if maxlen < 1:
            raise ValueError(f"queue_size: {maxlen!r}: must be >= 1")
        self.maxlen = maxlen
        self._q: deque = deque()

    def put(self, item: tuple) -> tuple | None:
        """Append (topic_stats, channel, data, log_time); returns the frame dropped to make room, else None."""
        dropped = None
        if len(self._q) >= self.maxlen:
            try:
                dropped = self._q.popleft()
            except IndexError:  # the sender emptied it meanwhile
                pass
        self._q.append(item)
        return dropped

    def __len__(self) -> int:
        return len(self._q)

    def take(self) -> list:
        """Every queued frame, oldest first (none: an empty list)."""
        out = []
        popleft = self._q.popleft
        while True:
            try:
                out.append(popleft())
            except IndexError:
                return out


@dataclass
class _Advertised:
    msgtype: str
    channel: object
    stats: TopicStats = field(default_factory=TopicStats)
    clients: set = field(default_factory=set)
    last: tuple | None = None  # (data, log_time) of a latched topic


class FoxgloveLive:
    """One Foxglove WebSocket server with a channel per advertised ROS topic."""

    def __init__(self, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, name: str = "cinecopter",
                 queue_size: int = 2000, message_backlog_size: int = 1024):
        import foxglove
        from foxglove.websocket import Capability

        self._foxglove = foxglove
        self.queue = FrameQueue(queue_size)
        self._topics: dict[str, _Advertised] = {}
        self._by_channel: dict[int, str] = {}
        self._lock = threading.Lock()
        self.unknown_subscriptions = 0
        self._reported: dict[str, int] = {}
        self.context = foxglove.Context()
        try:
            self.server = foxglove.start_server(
                name=name, host=host, port=port, context=self.context, server_listener=_Listener(self),
                capabilities=[Capability.Time], supported_encodings=[MESSAGE_ENCODING],
                message_backlog_size=message_backlog_size)
        except Exception as exc:  # the SDK raises a RuntimeError naming the OS error
            check_port(host, port)  # names the cause plainly when it is the address
            raise PortInUseError(f"Foxglove server: cannot listen on {host}:{port}: {exc}") from None
        self.host, self.port = host, self.server.port
        self._stop = threading.Event()
        self._sender = threading.Thread(target=self._send_loop, name="foxglove-sender", daemon=True)
        self._sender.start()

    # channels ---------------------------------------------------------------------------------------------------
    def advertise(self, topic: str, msgtype: str) -> bool:
        """Offer ``topic`` to clients with the full ROS 2 definition of ``msgtype``; False if already offered with
        that type. Raises UnknownMessageTypeError when the type's definition is not installed."""
        msgtype = normalize_type(msgtype)
        with self._lock:
            known = self._topics.get(topic)
            if known is not None and known.msgtype == msgtype:
                return False
        schema = self._foxglove.Schema(name=msgtype, encoding=SCHEMA_ENCODING,
                                       data=full_definition(msgtype).encode("utf-8"))
        channel = self._foxglove.Channel(topic, schema=schema, message_encoding=MESSAGE_ENCODING,
                                         context=self.context)
        with self._lock:
            old = self._topics.pop(topic, None)
            self._topics[topic] = _Advertised(msgtype, channel)
            self._by_channel[channel.id()] = topic
        if old is not None:  # the topic changed type: clients see the old channel go and the new one come
            self._close(old)
        return True

    def unadvertise(self, topic: str) -> None:
        with self._lock:
            old = self._topics.pop(topic, None)
        if old is not None:
            self._close(old)

    def _close(self, adv: _Advertised) -> None:
        with self._lock:
            self._by_channel.pop(adv.channel.id(), None)
        adv.channel.close()

    def topics(self) -> dict[str, str]:
        with self._lock:
            return {t: a.msgtype for t, a in self._topics.items()}

    def wanted(self) -> set[str]:
        """Topics at least one client is subscribed to."""
        with self._lock:
            return {t for t, a in self._topics.items() if a.clients}

    # the listener's view ----------------------------------------------------------------------------------------
    def _subscribed(self, client_id: int, channel_id: int, topic: str, on: bool) -> None:
        with self._lock:
            name = self._by_channel.get(channel_id)
            adv = self._topics.get(name) if name is not None else None
            if adv is None:
                self.unknown_subscriptions += 1
            elif on:
                adv.clients.add(client_id)
                if adv.last is not None:
                    dropped = self.queue.put((adv.stats, adv.channel, *adv.last))
                    if dropped is not None:
                        dropped[0].dropped += 1
            else:
                adv.clients.discard(client_id)
        if adv is None:
            log.warning("client %s: %s channel %s (%s), which is not advertised: ignored",
                        client_id, "subscribed to" if on else "unsubscribed from", channel_id, topic)
        else:
            log.info("client %s %s %s", client_id, "subscribed to" if on else "unsubscribed from", name)

    # messages ---------------------------------------------------------------------------------------------------
    def forwarder(self, topic: str, latched: bool = False) -> Callable[[bytes, int], None]:
        """A callback for the raw (CDR) messages of ``topic``: (data, log_time_ns) -> queued while a client listens,
        never blocking. ``latched``: keep the last frame for the clients that subscribe later."""
        with self._lock:
            adv = self._topics[topic]
            adv.last = None
        item_head = (adv.stats, adv.channel)
        put, clients = self.queue.put, adv.clients

        def forward(data: bytes, log_time: int) -> None:
            if latched:
                adv.last = (data, log_time)
            if not clients:
                return
            dropped = put((*item_head, data, log_time))
            if dropped is not None:
                dropped[0].dropped += 1
        return forward

    def _send_loop(self) -> None:
        # Polled, not signalled: a wake-up per frame (thousands per second of a lockstep flight, each a thread switch
        # and a handover of the interpreter lock in the recorder's process) cost the graph more than the frames.
        while not self._stop.wait(SEND_PERIOD):
            for stats, channel, data, log_time in self.queue.take():
                try:
                    channel.log(data, log_time=log_time)
                    stats.forwarded += 1
                except Exception as exc:  # noqa: BLE001 - a closed channel or a server going down: keep serving
                    stats.dropped += 1
                    log.debug("frame not sent: %s", exc)

    def broadcast_time(self, ns: int) -> None:
        """The graph's clock (simulation time) to clients, so Foxglove's timeline follows it."""
        self.server.broadcast_time(int(ns))

    def stats(self) -> dict[str, dict]:
        with self._lock:
            return {t: {"forwarded": a.stats.forwarded, "dropped": a.stats.dropped, "clients": len(a.clients)}
                    for t, a in self._topics.items()}

    def drop_reports(self) -> list[str]:
        """One line per topic whose dropped count grew since the last call (for the node's log)."""
        out = []
        for topic, s in self.stats().items():
            if s["dropped"] != self._reported.get(topic, 0):
                self._reported[topic] = s["dropped"]
                out.append(f"{topic}: {s['dropped']} frames dropped so far ({s['forwarded']} forwarded): "
                           f"the server fell behind the graph")
        return out

    def close(self) -> str:
        """Stop serving; returns the totals, for the node's last log line."""
        self._stop.set()
        self._sender.join(timeout=2.0)
        self.server.stop()
        totals = self.stats().values()
        return (f"{sum(s['forwarded'] for s in totals)} frames forwarded, {sum(s['dropped'] for s in totals)} dropped, "
                f"{self.unknown_subscriptions} subscriptions to unknown channels ignored")


class _Listener:
    """The SDK's ServerListener: subscriptions only (the server offers no client publishing, services or
    parameters, so it answers every other request with an error status itself)."""

    def __init__(self, live: FoxgloveLive):
        self._live = live

    def on_subscribe(self, client, channel) -> None:
        self._live._subscribed(client.id, channel.id, channel.topic, True)

    def on_unsubscribe(self, client, channel) -> None:
        self._live._subscribed(client.id, channel.id, channel.topic, False)

"""Intra-process delivery for composed nodes (nodes/container.py): what rclcpp's intra-process communication does,
which rclpy lacks.

A message that one composed node publishes on a topic that another composed node subscribes to is handed over as
the message object, on the process's executor thread (a queue drained by a task of that executor, so callbacks
still run one at a time, as they do on the EventsExecutor, which has no guard conditions), instead of being taken
from DDS by every subscriber. It is still published on DDS for the other processes (the recorder, the planner, a
viewer). Why: on the 100 Hz chain a DDS take costs a subscriber more than the callback's own work
(docs/benchmarks.md).

What stays on DDS: topics no composed node publishes, latched (transient-local) topics, and the subscriptions of
nodes that are not composed. A composed subscriber of a topic that a composed node publishes hears only the
composed publishers: another process publishing on the same topic is not heard (the graph has one publisher per
100 Hz topic, `docs/architecture.md`).
"""
from __future__ import annotations

import threading
from collections import defaultdict, deque

from rclpy.qos import DurabilityPolicy


class IntraProcessBus:
    """The topics published and subscribed inside one composed process.

    Nodes subscribe and advertise through :class:`ComposedNode` while they are built; :meth:`seal` then keeps a DDS
    subscription only where no composed node publishes, and later subscriptions are decided at once.
    """

    def __init__(self):
        self.local_topics: set[str] = set()  # topics some composed node publishes (volatile QoS)
        self._subscribers: dict[str, list] = defaultdict(list)
        self._pending_dds: list = []  # (node, subscription, topic, callback) made before seal
        self._sealed = False
        self._queue: deque = deque()
        self._lock = threading.Lock()
        self._scheduled = False
        self._executor = None
        self.delivered = 0

    # -- building ---------------------------------------------------------------------------------------------
    def advertise(self, topic: str, qos) -> bool:
        """A composed publisher on ``topic``: True when its messages are delivered in the process."""
        if _latched(qos):
            return False
        self.local_topics.add(topic)
        return True

    def subscribe(self, node, topic: str, callback, qos, make_dds):
        """A composed subscription: ``callback`` takes a message object; ``make_dds()`` creates the DDS one.
        Returns the DDS subscription, or a :class:`LocalSubscription` once sealed on a local topic."""
        if _latched(qos):
            return make_dds()
        if self._sealed:
            if topic in self.local_topics:
                handle = LocalSubscription(node, topic, callback)
                self._subscribers[topic].append(handle)
                return handle
            return make_dds()
        sub = make_dds()
        self._pending_dds.append((node, sub, topic, callback))
        return sub

    def subscriber_nodes(self, topic: str) -> set[tuple[str, str]]:
        """(namespace, name) of the composed nodes that ``topic`` is delivered to in the process (the graph's
        introspection does not see them: they have no DDS subscription)."""
        return {(h.node_namespace, h.node_name) for h in self._subscribers.get(topic, ())}

    def seal(self, executor) -> None:
        """After every composed node is built and added to ``executor``: move the subscriptions of local topics off
        DDS; deliveries run as tasks of ``executor`` from now on."""
        for node, sub, topic, callback in self._pending_dds:
            if topic in self.local_topics:
                node.destroy_subscription(sub)
                self._subscribers[topic].append(LocalSubscription(node, topic, callback))
        self._pending_dds.clear()
        self._executor = executor
        self._sealed = True

    def unsubscribe(self, handle) -> None:
        """Forget a local subscription, or a DDS one destroyed before :meth:`seal` (rclpy's TimeSource
        subscription that ros/cdr.py's take_over_sim_clock replaces)."""
        self._pending_dds = [entry for entry in self._pending_dds if entry[1] is not handle]
        subs = self._subscribers.get(getattr(handle, "topic_name", ""), [])
        if handle in subs:
            subs.remove(handle)

    # -- delivery (any thread) --------------------------------------------------------------------------------
    def deliver(self, topic: str, msg) -> None:
        subs = self._subscribers.get(topic)
        if not subs or self._executor is None:
            return
        with self._lock:
            self._queue.append((topic, msg))
            wake = not self._scheduled
            self._scheduled = True
        if wake:
            self._executor.create_task(self._drain)

    def _drain(self) -> None:
        while True:
            with self._lock:
                if not self._queue:
                    self._scheduled = False
                    return
                topic, msg = self._queue.popleft()
            for handle in list(self._subscribers.get(topic, ())):
                handle.callback(msg)
                self.delivered += 1


class LocalSubscription:
    """A subscription served by the bus (what ``create_subscription`` returns for a local topic once sealed)."""

    def __init__(self, node, topic: str, callback):
        self.topic_name, self.callback = topic, callback
        self.node_namespace, self.node_name = node.get_namespace(), node.get_name()


class LocalPublisher:
    """A composed node's publisher: DDS for the other processes, then the bus for the composed subscribers."""

    def __init__(self, publisher, bus: IntraProcessBus, topic: str):
        self._publisher, self._bus, self.topic = publisher, bus, topic

    def publish(self, msg) -> None:
        self._publisher.publish(msg)
        self._bus.deliver(self.topic, msg)

    def __getattr__(self, name):  # get_subscription_count, topic_name, handle, destroy...
        return getattr(self._publisher, name)


def _latched(qos) -> bool:
    return getattr(qos, "durability", None) == DurabilityPolicy.TRANSIENT_LOCAL


def composed_class(cls, bus: IntraProcessBus):
    """``cls`` (an rclpy Node subclass) whose publishers and subscriptions go through ``bus``."""

    class ComposedNode(cls):
        intra_process = bus

        def create_publisher(self, msg_type, topic, qos_profile, **kwargs):
            pub = super().create_publisher(msg_type, topic, qos_profile, **kwargs)
            name = pub.topic_name
            return LocalPublisher(pub, bus, name) if bus.advertise(name, qos_profile) else pub

        def create_subscription(self, msg_type, topic, callback, qos_profile, *, raw=False, **kwargs):
            make = lambda: super(ComposedNode, self).create_subscription(  # noqa: E731
                msg_type, topic, callback, qos_profile, raw=raw, **kwargs)
            if raw:  # subscribe_decoded hands the bus its message callback itself (ros/cdr.py)
                return make()
            return bus.subscribe(self, self.resolve_topic_name(topic), callback, qos_profile, make)

        def destroy_subscription(self, subscription):
            bus.unsubscribe(subscription)
            if isinstance(subscription, LocalSubscription):
                return True
            return super().destroy_subscription(subscription)

    ComposedNode.__name__ = ComposedNode.__qualname__ = f"Composed{cls.__name__}"
    return ComposedNode


def local_subscribers(node, topic: str) -> set[tuple[str, str]]:
    """(namespace, name) of the nodes composed with ``node`` that take ``topic`` in the process; empty when
    ``node`` is not composed."""
    bus = getattr(node, "intra_process", None)
    return set() if bus is None else bus.subscriber_nodes(topic)

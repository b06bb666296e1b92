"""`cinecopter topic list|echo TOPIC` through rclpy (no ros2cli on PyPI)."""
from __future__ import annotations

import json
import sys
import time

import rclpy
import yaml
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from cinecopter_ros.cli.exits import EXIT_OK, EXIT_UNREACHABLE, fail
from cinecopter_ros.cli.rosclient import client_node
from cinecopter_ros.ros.message_utils import import_type, to_plain


def add_parser(sub) -> None:
    p = sub.add_parser("topic", help="list topics or print messages of one")
    p.add_argument("action", choices=["list", "echo"])
    p.add_argument("topic", nargs="?")
    p.add_argument("--count", type=int, default=0, help="echo: stop after N messages (default: until Ctrl-C)")
    p.add_argument("--timeout", type=float, default=5.0, help="seconds to wait for discovery (list) or a first message (echo with --count)")
    p.add_argument("--json", action="store_true", help="one JSON document per line")
    p.set_defaults(func=run)


def _types(node, wait: float, settle: float = 2.0) -> dict[str, list[str]]:
    """Topics and types once discovery has settled (nothing new for ``settle`` s), at most ``wait`` s."""
    start = time.monotonic()
    seen: dict[str, list[str]] = {}
    changed = start
    while time.monotonic() - start < wait:
        rclpy.spin_once(node, timeout_sec=0.1)
        now = dict(node.get_topic_names_and_types())
        if now != seen:
            seen, changed = now, time.monotonic()
        elif seen and time.monotonic() - changed > settle:
            break
    return seen


def run(args) -> int:
    if args.action == "echo" and not args.topic:
        print("error: topic echo needs a TOPIC", file=sys.stderr)
        return 2
    with client_node() as node:
        if args.action == "list":
            topics = _types(node, args.timeout)
            if args.json:
                print(json.dumps({name: types for name, types in sorted(topics.items())}))
            else:
                for name, types in sorted(topics.items()):
                    print(f"{name} [{', '.join(types)}]")
            return EXIT_OK
        deadline = time.monotonic() + args.timeout
        types: list[str] = []
        # A topic is known as soon as any endpoint is (a subscriber, say): wait for a publisher, whose QoS decides
        # ours (a latched topic needs a transient-local subscription to receive what was published before).
        while not (types and node.count_publishers(args.topic)) and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
            types = dict(node.get_topic_names_and_types()).get(args.topic, [])
        if not types or not node.count_publishers(args.topic):
            return fail(f"topic {args.topic} has no publisher", EXIT_UNREACHABLE)
        msg_type = import_type(types[0])
        # Match latched publishers too: a transient-local request still receives volatile publishers' messages.
        durable = any(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                      for i in node.get_publishers_info_by_topic(args.topic))
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL if durable else DurabilityPolicy.VOLATILE)
        received = []

        def on_msg(msg):
            received.append(msg)
            data = to_plain(msg)
            print(json.dumps(data) if args.json else yaml.safe_dump(data, sort_keys=False) + "---", flush=True)

        node.create_subscription(msg_type, args.topic, on_msg, qos)
        try:
            while not args.count or len(received) < args.count:
                rclpy.spin_once(node, timeout_sec=0.1)
                if args.count and not received and time.monotonic() > deadline + args.timeout:
                    return fail(f"no message on {args.topic} within {2 * args.timeout:.0f} s", EXIT_UNREACHABLE)
        except KeyboardInterrupt:
            pass
    return EXIT_OK

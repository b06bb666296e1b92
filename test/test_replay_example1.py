"""The committed bag of example 1: every message decodes with two independent readers (rosbags, mcap-ros2-support)
and replaying it with the player node (its own process) republishes the same topics, the same message counts and
the same bytes, in order."""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from cinecopter_ros.bag.info import read_info
from cinecopter_ros.bag.ros_types import message_class

ROOT = Path(__file__).resolve().parents[1]
BAG = ROOT / "bags" / "example1.mcap"
PLAYER = "cinecopter_ros.nodes.player_node"
RATE = 5.0


@pytest.fixture(scope="module")
def info():
    return read_info(BAG)


@pytest.fixture(scope="module")
def recorded():
    """topic -> list of serialized messages in log-time order (the bytes the player must republish)."""
    out: dict = {}
    with open(BAG, "rb") as f:
        for _s, channel, message in make_reader(f).iter_messages(log_time_order=True):
            out.setdefault(channel.topic, []).append(message.data)
    return out


def test_committed_bag_is_small_and_a_whole_flight(info):
    assert BAG.stat().st_size < 5_000_000
    names = {t.name for t in info.topics}
    assert {"/flight_plan/active", "/trajectory/active", "/mission/flat_setpoint", "/drone/odom", "/camera/pose",
            "/camera/reference", "/diagnostics", "/clock", "/rosout"} <= names
    counts = {t.name: t.count for t in info.topics}
    assert counts["/mission/flat_setpoint"] > 1000 and counts["/trajectory/active"] == 1


def test_every_message_decodes_with_rosbags_and_mcap_ros2(info):
    expected = {t.name: t.count for t in info.topics if t.count}
    assert sum(expected.values()) == info.message_count
    by_rosbags, x_rosbags = {}, []
    with AnyReader([BAG]) as reader:
        for conn, _t, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            by_rosbags[conn.topic] = by_rosbags.get(conn.topic, 0) + 1
            if conn.topic == "/drone/odom":
                x_rosbags.append(msg.pose.pose.position.x)
            if conn.topic == "/trajectory/active":
                traj_rosbags = msg
    by_mcap, x_mcap = {}, []
    with open(BAG, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _s, ch, _m, msg in reader.iter_decoded_messages(log_time_order=False):
            by_mcap[ch.topic] = by_mcap.get(ch.topic, 0) + 1
            if ch.topic == "/drone/odom":
                x_mcap.append(msg.pose.pose.position.x)
            if ch.topic == "/trajectory/active":
                traj_mcap = msg
    assert by_rosbags == expected == by_mcap
    np.testing.assert_array_equal(sorted(x_rosbags), sorted(x_mcap))
    assert max(x_mcap) > 19.0  # the flight reaches w3 = (20, 12, 5)
    # nested custom types decode the same in both readers
    assert len(traj_rosbags.pieces) == len(traj_mcap.pieces) == 3
    np.testing.assert_array_equal(traj_rosbags.pieces[2].control_points, traj_mcap.pieces[2].control_points)
    assert list(traj_rosbags.margin_names) == list(traj_mcap.margin_names)


@pytest.mark.graph
def test_replay_republishes_the_same_topics_counts_and_bytes(info, recorded, ros_client, start_node):
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    topics = {t.name: t for t in info.topics if t.count}
    received: dict = {name: [] for name in topics}
    for name, t in topics.items():
        latched = any(p.get("durability") == "transient_local" for p in t.offered_qos_profiles)
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
        ros_client.node.create_subscription(message_class(t.type), name, received[name].append, qos, raw=True)
    known = {name: set(recorded[name]) for name in topics}

    def replayed(name):
        # only the bag's messages: the player's own /rosout lines (and anything another graph that happens to
        # share the domain publishes) are not part of the replay
        return [bytes(m) for m in received[name] if bytes(m) in known[name]]

    player = start_node(PLAYER, "-p", f"bag:={BAG}", "-p", f"rate:={RATE}", "-p", "wait_for_subscribers:=15.0",
                        "-p", "topics:=[" + ",".join(f"'{n}'" for n in topics) + "]")
    deadline = time.monotonic() + 15.0 + info.duration_s / RATE + 25.0
    while time.monotonic() < deadline:
        ros_client.spin_for(0.2)
        if all(len(received[n]) >= topics[n].count and len(replayed(n)) >= topics[n].count for n in topics):
            break
        if not player.alive():
            # what the player's subscribers acknowledged is in this reader's history: take it all
            deadline = min(deadline, time.monotonic() + 5.0)
    ros_client.spin_for(0.5)
    assert player.proc.wait(30) == 0, player.output()[-3000:]
    counts = {n: len(replayed(n)) for n in topics}
    assert counts == {n: t.count for n, t in topics.items()}, player.output()[-2000:]
    for name in topics:
        assert replayed(name) == recorded[name], name  # same bytes, same order
    assert "published %d messages" % sum(t.count for t in topics.values()) in player.output()

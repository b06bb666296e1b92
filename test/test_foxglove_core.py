"""The bridge's core (viz/foxglove_server.py) without ROS: every frame handed to it is either sent or counted as
dropped; a client that never reads does not block the producer, and other clients are still served."""
from __future__ import annotations

import socket
import time

import pytest

from foxglove_client import FoxgloveClient
from cinecopter_ros.viz.foxglove_server import FoxgloveLive, FrameQueue, PortInUseError, check_port


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_frame_queue_drops_the_oldest_and_says_which():
    q = FrameQueue(3)
    dropped = [q.put((i,)) for i in range(5)]
    assert dropped == [None, None, None, (0,), (1,)]
    assert q.take() == [(2,), (3,), (4,)] and q.take() == []
    with pytest.raises(ValueError):
        FrameQueue(0)


def _cdr_string(text: str) -> bytes:
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    return bytes(store.serialize_cdr(store.types["std_msgs/msg/String"](data=text), "std_msgs/msg/String"))


def test_every_frame_is_sent_or_counted_and_a_stalled_client_blocks_nothing():
    live = FoxgloveLive(port=free_port(), queue_size=4, message_backlog_size=8)
    try:
        assert live.advertise("/chatter", "std_msgs/msg/String") and not live.advertise("/chatter", "std_msgs/String")
        url = f"ws://127.0.0.1:{live.port}"
        stalled = FoxgloveClient(url)            # subscribes, then never reads again
        assert stalled.wait_for(lambda: stalled.channel("/chatter"), timeout=10)
        stalled.subscribe([stalled.channel("/chatter")["id"]])
        reader = FoxgloveClient(url)
        assert reader.wait_for(lambda: reader.channel("/chatter"), timeout=10)
        sub = reader.subscribe([reader.channel("/chatter")["id"]])[reader.channel("/chatter")["id"]]
        assert wait(lambda: live.wanted() == {"/chatter"} and live.stats()["/chatter"]["clients"] == 2)
        forward = live.forwarder("/chatter")
        n = 20000
        payload = _cdr_string("x" * 200)
        started = time.monotonic()
        for i in range(n):
            forward(payload, i)
        put_s = time.monotonic() - started
        assert wait(lambda: len(live.queue) == 0 and
                    sum(live.stats()["/chatter"][k] for k in ("forwarded", "dropped")) == n, timeout=20)
        s = live.stats()["/chatter"]
        print(f"{n} frames put in {put_s:.3f} s: {s['forwarded']} sent, {s['dropped']} dropped")
        assert s["forwarded"] + s["dropped"] == n and s["forwarded"] > 0
        # then at a pace the server keeps up with (a burst into a 4-frame queue may leave it only a handful, 8 in
        # one run): the reading client gets them while the stalled one still blocks nothing, in order, decodable
        for i in range(n, n + 50):
            forward(payload, i)
            time.sleep(0.005)
        assert wait(lambda: len(live.queue) == 0, timeout=20)
        reader.pump(2.0)
        got = [t for t, _ in reader.messages[sub]]
        print(f"paced: {len([t for t in got if t >= n])} of 50 frames received")
        assert got == sorted(got) and len([t for t in got if t >= n]) >= 25, got[-60:]
        assert reader.decode(sub, reader.messages[sub][-1][1]).data == "x" * 200
        stalled.ws.socket.close()
        reader.close()
    finally:
        live.close()


def test_frames_without_a_client_are_not_queued_and_a_latched_one_reaches_a_late_client():
    """What lets the recorder feed every topic it records: nothing is queued while no client listens, and the
    last frame of a latched topic reaches a client that subscribes after it was published."""
    live = FoxgloveLive(port=free_port())
    try:
        live.advertise("/chatter", "std_msgs/msg/String")
        live.advertise("/plan", "std_msgs/msg/String")
        chatter, plan = live.forwarder("/chatter"), live.forwarder("/plan", latched=True)
        for i in range(100):
            chatter(_cdr_string(f"c{i}"), i)
        plan(_cdr_string("old plan"), 1)
        plan(_cdr_string("the plan"), 2)
        assert len(live.queue) == 0 and live.stats()["/chatter"]["forwarded"] == 0
        client = FoxgloveClient(f"ws://127.0.0.1:{live.port}")
        assert client.wait_for(lambda: client.channel("/plan") and client.channel("/chatter"), timeout=10)
        subs = client.subscribe([client.channel(t)["id"] for t in ("/plan", "/chatter")])
        sub_plan, sub_chatter = (subs[client.channel(t)["id"]] for t in ("/plan", "/chatter"))
        assert client.wait_for(lambda: client.messages[sub_plan], timeout=10)
        assert wait(lambda: live.wanted() == {"/plan", "/chatter"})
        chatter(_cdr_string("after"), 200)
        assert client.wait_for(lambda: client.messages[sub_chatter], timeout=10)
        client.pump(0.5)
        assert [client.decode(sub_plan, m).data for _, m in client.messages[sub_plan]] == ["the plan"]
        assert [client.decode(sub_chatter, m).data for _, m in client.messages[sub_chatter]] == ["after"]
        client.close()
    finally:
        live.close()


def wait(predicate, timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return False


def test_a_taken_port_is_named():
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(PortInUseError, match=f"127.0.0.1:{port}: already in use"):
            check_port("127.0.0.1", port)
        with pytest.raises(PortInUseError, match=f"127.0.0.1:{port}"):
            FoxgloveLive(port=port)

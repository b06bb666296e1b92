"""Bag core without a ROS graph: schema text, rosbag2 layout, independent readers, info, recover,
type change, full disk, QoS serialization, playback schedule."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import yaml
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader

from cinecopter_ros.bag import qos
from cinecopter_ros.bag.errors import BagError, DiskFullError, InvalidBagError
from cinecopter_ros.bag.info import read_info
from cinecopter_ros.bag.player import PlaybackBag, PlayOptions, bag_time, play, wall_time
from cinecopter_ros.bag.recorder import Recorder, TopicSelector
from cinecopter_ros.bag.recover import recover
from cinecopter_ros.bag.schema import (DELIMITER, UnknownMessageTypeError, full_definition, msg_text,
                                       type_hash)
from cinecopter_ros.bag.writer import BagWriter

ROOT = Path(__file__).resolve().parents[1]


def _odom(i: int):
    from nav_msgs.msg import Odometry
    m = Odometry()
    m.header.frame_id = "map"
    m.header.stamp.sec = i
    m.child_frame_id = "base_link"
    m.pose.pose.position.x = float(i)
    m.twist.twist.linear.z = -0.5 * i
    return m


def _write_sample(path: Path, n: int = 200, flush_every: int | None = None) -> dict:
    """A bag with three topics of different types, one of them transient-local."""
    from geometry_msgs.msg import PoseStamped
    from std_msgs.msg import String
    w = BagWriter(path, chunk_size=4096)
    c_odom = w.add_topic("/drone/odom", "nav_msgs/msg/Odometry", offered_qos_profiles=[qos.profile()])
    c_pose = w.add_topic("/camera/pose", "geometry_msgs/msg/PoseStamped", offered_qos_profiles=[qos.profile()])
    c_plan = w.add_topic("/flight_plan/active_name", "std_msgs/msg/String",
                         offered_qos_profiles=[qos.profile(depth=1, durability="transient_local")])
    w.write(c_plan, serialize_message(String(data="plan-1")), 1_000)
    for i in range(n):
        t = 1_000_000 + i * 10_000_000
        w.write(c_odom, serialize_message(_odom(i)), t)
        p = PoseStamped()
        p.pose.orientation.w = 1.0
        p.pose.position.y = float(i)
        w.write(c_pose, serialize_message(p), t + 1)
        if flush_every and i % flush_every == flush_every - 1:
            w.flush()
    w.close()
    return {"/drone/odom": n, "/camera/pose": n, "/flight_plan/active_name": 1}


# --- schema ---------------------------------------------------------------------------------------------

def test_full_definition_has_rosbag2_layout_with_every_nested_type_once():
    text = full_definition("nav_msgs/msg/Odometry")
    parts = text.split("\n" + DELIMITER + "\n")
    assert parts[0] == msg_text("nav_msgs/msg/Odometry")
    names = [p.split("\n", 1)[0] for p in parts[1:]]
    assert all(n.startswith("MSG: ") for n in names)
    names = [n[5:] for n in names]
    # depth first, sorted per level, each type once (rosbag2's LocalMessageDefinitionSource)
    assert names == ["geometry_msgs/PoseWithCovariance", "geometry_msgs/Pose", "geometry_msgs/Point",
                     "geometry_msgs/Quaternion", "geometry_msgs/TwistWithCovariance", "geometry_msgs/Twist",
                     "geometry_msgs/Vector3", "std_msgs/Header", "builtin_interfaces/Time"]
    assert parts[8].split("\n", 1)[1] == msg_text("std_msgs/msg/Header")
    assert type_hash("nav_msgs/msg/Odometry").startswith("RIHS01_") and len(type_hash("nav_msgs/msg/Odometry")) == 71


def test_unknown_and_malformed_types_are_named_in_the_error():
    with pytest.raises(UnknownMessageTypeError, match="nonexistent_msgs/msg/Foo"):
        full_definition("nonexistent_msgs/msg/Foo")
    with pytest.raises(UnknownMessageTypeError, match="expected 'pkg/msg/Type'"):
        full_definition("not a type")
    assert type_hash("nonexistent_msgs/msg/Foo") == ""


# --- layout and independent readers ------------------------------------------------------------------

def test_every_message_decodes_with_rosbags_and_mcap_ros2(tmp_path):
    path = tmp_path / "sample.mcap"
    counts = _write_sample(path)
    with AnyReader([path]) as reader:
        got = {}
        xs = []
        for conn, _t, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            got[conn.topic] = got.get(conn.topic, 0) + 1
            if conn.topic == "/drone/odom":
                xs.append(msg.pose.pose.position.x)
        assert got == counts
        assert xs == [float(i) for i in range(counts["/drone/odom"])]
        plan = next(c for c in reader.connections if c.topic == "/flight_plan/active_name")
        assert plan.ext.offered_qos_profiles[0].durability.name == "TRANSIENT_LOCAL"
        assert plan.ext.offered_qos_profiles[0].depth == 1
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        got = {}
        for _s, ch, _m, dec in reader.iter_decoded_messages():
            got[ch.topic] = got.get(ch.topic, 0) + 1
            if ch.topic == "/camera/pose":
                assert dec.pose.orientation.w == 1.0
        assert got == counts


def test_layout_profile_schemas_channels_metadata_and_statistics(tmp_path):
    path = tmp_path / "sample.mcap"
    counts = _write_sample(path)
    with open(path, "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary.statistics.message_count == sum(counts.values())
        assert summary.statistics.chunk_count > 1
        assert {ci.compression for ci in summary.chunk_indexes} == {"zstd"}
        assert all(ci.message_index_length > 0 for ci in summary.chunk_indexes)
        for ch in summary.channels.values():
            sch = summary.schemas[ch.schema_id]
            assert ch.message_encoding == "cdr" and sch.encoding == "ros2msg"
            assert sch.data.decode() == full_definition(sch.name)
            assert set(ch.metadata) == {"offered_qos_profiles", "topic_type_hash"}
            assert ch.metadata["topic_type_hash"] == type_hash(sch.name)
            profiles = yaml.safe_load(ch.metadata["offered_qos_profiles"])
            assert profiles[0]["reliability"] == "reliable" and profiles[0]["history"] == "keep_last"
        meta = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
        assert len(meta) == 1
        info = yaml.safe_load(meta[0].metadata["serialized_metadata"])
    assert info["version"] == 9 and info["storage_identifier"] == "mcap" and info["ros_distro"] == "jazzy"
    assert info["message_count"] == sum(counts.values())
    assert {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]} == counts
    assert info["starting_time"]["nanoseconds_since_epoch"] == 1_000
    assert info["duration"]["nanoseconds"] == 1_000_000 + 199 * 10_000_000 + 1 - 1_000
    assert info["relative_file_paths"] == ["sample.mcap"]


def test_pymcap_cli_reads_the_summary_without_a_scan(tmp_path):
    import shutil
    exe = Path(sys.executable).parent / "pymcap-cli"
    if not exe.exists() and shutil.which("pymcap-cli") is None:
        pytest.skip("pymcap-cli not installed")
    from std_msgs.msg import ByteMultiArray
    path = tmp_path / "big.mcap"
    w = BagWriter(path, compression="lz4")
    c = w.add_topic("/blob", "std_msgs/msg/ByteMultiArray")
    for i in range(300):
        m = ByteMultiArray()
        m.data = [bytes([b]) for b in os.urandom(8000)]
        w.write(c, serialize_message(m), 10 + i)
    w.close()
    out = subprocess.run([str(exe), "--debug-io", "info", "--json", str(path)], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    text = out.stdout
    stats = json.loads(text[text.index("{"):])["statistics"]
    assert stats["message_count"] == 300 and stats["channel_count"] == 1
    # the I/O statistics go to stderr or stdout depending on the version: find "Read Bytes"
    io_text = out.stderr + text[:text.index("{")]
    read_line = next(line for line in io_text.splitlines() if "Read Bytes" in line)
    read_bytes = int("".join(ch for ch in read_line.split("Read Bytes")[1] if ch.isdigit()))
    assert read_bytes < 0.05 * path.stat().st_size, (read_bytes, path.stat().st_size)


# --- info errors -----------------------------------------------------------------------------------------

def test_info_reads_summary_and_rejects_bad_files_with_clear_errors(tmp_path):
    path = tmp_path / "sample.mcap"
    counts = _write_sample(path)
    info = read_info(path)
    assert {t.name: t.count for t in info.topics} == counts
    assert info.message_count == 401 and info.profile == "ros2"
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(InvalidBagError, match="truncated or not finalized.*recover"):
        read_info(cut)
    notmcap = tmp_path / "x.mcap"
    notmcap.write_text("hello, this is not a bag at all" * 10)
    with pytest.raises(InvalidBagError, match="not an MCAP file"):
        read_info(notmcap)
    with pytest.raises(InvalidBagError, match="no such file"):
        read_info(tmp_path / "missing.mcap")
    # valid magic at both ends but a garbled footer/summary
    bad = bytearray(data)
    bad[-30:-8] = b"\xff" * 22
    garbled = tmp_path / "garbled.mcap"
    garbled.write_bytes(bytes(bad))
    with pytest.raises(InvalidBagError, match="corrupt MCAP summary|truncated"):
        read_info(garbled)


# --- crash safety and recover ------------------------------------------------------------------------------

def _linear_count(path: Path) -> tuple[int, str]:
    n = 0
    with open(path, "rb") as f:
        try:
            for _s, _c, _m in NonSeekingReader(f).iter_messages(log_time_order=False):
                n += 1
        except McapError as exc:
            return n, type(exc).__name__
    return n, ""


def test_truncated_file_reads_linearly_up_to_last_flush_and_recovers(tmp_path):
    path = tmp_path / "sample.mcap"
    _write_sample(path, n=200, flush_every=50)
    data = path.read_bytes()
    with open(path, "rb") as f:
        ends = sorted(ci.chunk_start_offset + ci.chunk_length for ci in make_reader(f).get_summary().chunk_indexes)
    assert len(ends) >= 4
    # cut in the middle of the chunk after the third flush point
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: ends[-1] - 10])
    n_linear, err = _linear_count(cut)
    assert err == "EndOfFile"
    rec = tmp_path / "rec.mcap"
    report = recover(cut, rec)
    assert report.messages == n_linear and not report.complete and "byte" in report.stopped_reason
    with AnyReader([rec]) as reader:
        total = sum(1 for conn, _t, raw in reader.messages() if reader.deserialize(raw, conn.msgtype))
        assert total == n_linear
        assert {c.topic for c in reader.connections} == {"/drone/odom", "/camera/pose", "/flight_plan/active_name"}
    assert n_linear >= 1 + 2 * 150 - 2  # at most the last (unflushed) chunk is lost
    assert read_info(rec).message_count == n_linear


def test_recover_skips_a_corrupt_chunk_and_keeps_the_rest(tmp_path):
    path = tmp_path / "sample.mcap"
    _write_sample(path, n=200, flush_every=50)
    with open(path, "rb") as f:
        chunks = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    victim = chunks[1]
    data = bytearray(path.read_bytes())
    # overwrite compressed payload bytes in the middle of the second chunk (its header stays intact)
    mid = victim.chunk_start_offset + victim.chunk_length // 2
    data[mid: mid + 64] = b"\x00" * 64
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    report = recover(bad, tmp_path / "rec.mcap")
    assert report.chunks_skipped == 1
    assert 0 < report.messages < 401
    with AnyReader([tmp_path / "rec.mcap"]) as reader:
        assert sum(1 for _ in reader.messages()) == report.messages


def test_recover_refuses_non_mcap_and_same_output(tmp_path):
    p = tmp_path / "x.mcap"
    p.write_bytes(b"garbage" * 100)
    with pytest.raises(InvalidBagError, match="not an MCAP file"):
        recover(p, tmp_path / "y.mcap")
    with pytest.raises(BagError, match="differ"):
        recover(p, p)


# --- recorder core: selection, type change, full disk ----------------------------------------------------

def test_topic_selection_all_list_regex_exclude_hidden():
    assert TopicSelector().matches("/drone/odom")
    assert not TopicSelector().matches("/mission/execute/_action/status")
    assert TopicSelector(include_hidden=True).matches("/mission/execute/_action/status")
    s = TopicSelector(["/a"], regex=r"/camera/.*", exclude=r".*/zoom")
    assert [s.matches(t) for t in ("/a", "/camera/pose", "/camera/zoom", "/b")] == [True, True, False, False]
    with pytest.raises(ValueError, match="regex.*invalid"):
        TopicSelector(regex="(")
    with pytest.raises(ValueError, match="absolute topic name"):
        TopicSelector(["odom"])


def test_the_recorder_says_once_per_topic_when_its_first_message_arrives(tmp_path):
    """Subscribed is not receiving (DDS matches a late joiner later): the user is told when a topic starts."""
    from std_msgs.msg import String
    said = []
    rec = Recorder(BagWriter(tmp_path / "t.mcap"), info=said.append)
    x = rec.offer("/x", "std_msgs/msg/String", [qos.profile()])
    y = rec.offer("/y", "std_msgs/msg/String", [qos.profile()])
    assert said == []
    for i in range(3):
        assert rec.record(x, "/x", serialize_message(String(data=str(i))), 10 + i)
    assert said == ["receiving /x"]
    assert rec.record(y, "/y", serialize_message(String(data="y")), 20)
    assert said == ["receiving /x", "receiving /y"]
    rec.close()


def test_type_change_is_refused_with_a_warning_and_first_type_kept(tmp_path):
    from std_msgs.msg import Int32, String
    warnings = []
    rec = Recorder(BagWriter(tmp_path / "t.mcap"), warn=warnings.append)
    ch = rec.offer("/x", "std_msgs/msg/String", [qos.profile()])
    assert rec.record(ch, "/x", serialize_message(String(data="a")), 10)
    assert rec.offer("/x", "std_msgs/msg/Int32") is None
    assert rec.offer("/x", "std_msgs/msg/Int32") is None  # warned once only
    rec.refuse("/x", 3)
    assert len(warnings) == 1 and "/x" in warnings[0] and "std_msgs/msg/String" in warnings[0] \
        and "std_msgs/msg/Int32" in warnings[0] and "refused" in warnings[0]
    assert rec.offer("/y", "nonexistent_msgs/msg/Foo") is None and "nonexistent_msgs/msg/Foo" in warnings[1]
    assert rec.record(ch, "/x", serialize_message(String(data="b")), 20)
    rec.close()
    assert rec.stats.refused == {"/x": 3}
    with AnyReader([tmp_path / "t.mcap"]) as reader:
        assert [(c.topic, c.msgtype) for c in reader.connections] == [("/x", "std_msgs/msg/String")]
        assert [reader.deserialize(r, c.msgtype).data for c, _t, r in reader.messages()] == ["a", "b"]
    del Int32


_DISK_FULL_CHILD = textwrap.dedent("""
    import json, os, resource, signal, sys
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String
    from cinecopter_ros.bag.errors import DiskFullError
    from cinecopter_ros.bag.recorder import Recorder
    from cinecopter_ros.bag.writer import BagWriter
    path = sys.argv[1]
    resource.setrlimit(resource.RLIMIT_FSIZE, (200_000, 200_000))  # the file may not grow past 200 kB
    warnings = []
    rec = Recorder(BagWriter(path, chunk_size=8192, compression="none"), warn=warnings.append)
    ch = rec.offer("/fill", "std_msgs/msg/String")
    i = 0
    while rec.record(ch, "/fill", serialize_message(String(data=f"{i:08d}" * 50)), 1000 + i):
        i += 1
        if i % 40 == 0:
            rec.flush()
    rec.close()
    print(json.dumps({"accepted": i, "flushed": rec.writer.flushed_offset, "error": str(rec.failed),
                      "kind": type(rec.failed).__name__, "warnings": warnings}))
""")


def test_full_disk_gives_a_clear_error_and_keeps_the_flushed_part_readable(tmp_path):
    path = tmp_path / "full.mcap"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-c", _DISK_FULL_CHILD, str(path)], capture_output=True, text=True,
                         env=env, timeout=60)
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert res["kind"] == DiskFullError.__name__
    assert "write failed" in res["error"] and "recover" in res["error"] and str(path) in res["error"]
    assert len(res["warnings"]) == 1
    assert path.stat().st_size == res["flushed"] <= 200_000
    n_linear, err = _linear_count(path)
    assert err == "EndOfFile"  # clean end at a record boundary, nothing garbled
    # only the chunk being written when the limit hit is lost (chunks close at 8 kB or every 40 messages)
    assert res["accepted"] - 40 <= n_linear < res["accepted"] and n_linear > 100
    report = recover(path, tmp_path / "rec.mcap")
    assert report.messages == n_linear


# --- QoS serialization -------------------------------------------------------------------------------------

def test_qos_yaml_is_rosbag2_v9_and_reads_v8_integers():
    text = qos.dump_profiles([qos.profile(depth=1, durability="transient_local")])
    assert text.startswith("- history: keep_last\n  depth: 1\n  reliability: reliable\n  durability: transient_local\n")
    assert "sec: 9223372036\n    nsec: 854775807" in text
    v8 = "- history: 1\n  depth: 5\n  reliability: 2\n  durability: 1\n  deadline: {sec: 2147483647, nsec: 4294967295}\n" \
         "  lifespan: {sec: 0, nsec: 0}\n  liveliness: 1\n  liveliness_lease_duration: {sec: 0, nsec: 0}\n" \
         "  avoid_ros_namespace_conventions: false\n"
    (p,) = qos.parse_profiles(v8)
    assert (p["history"], p["depth"], p["reliability"], p["durability"]) == ("keep_last", 5, "best_effort", "transient_local")
    assert p["deadline"] == qos.INFINITE
    with pytest.raises(qos.QosFormatError, match="reliability"):
        qos.parse_profiles("- {history: keep_last, depth: 1, reliability: sometimes, durability: volatile}")
    # discovery carries no depth: transient-local topics replay with depth 1, others with 10 (docs/ros-interfaces.md)
    latched = qos.profile(history="unknown", depth=0, durability="transient_local")
    assert qos.offer_for_playback([latched])["depth"] == 1
    # volatile: deep enough for the bursts of a bag (depth does not take part in matching)
    assert qos.offer_for_playback([qos.profile(history="unknown", depth=0)])["depth"] == qos.PLAYBACK_VOLATILE_DEPTH
    assert qos.request_for_offers([latched, latched]) == ("reliable", "transient_local")
    assert qos.request_for_offers([latched, qos.profile(reliability="best_effort")]) == ("best_effort", "volatile")


# --- playback schedule ----------------------------------------------------------------------------------

def test_schedule_mapping_and_play_order_with_filter_offset_and_loop(tmp_path):
    assert wall_time(3_000_000_000, 1_000_000_000, 10.0, 2.0) == pytest.approx(11.0)
    assert bag_time(11.0, 1_000_000_000, 10.0, 2.0) == 3_000_000_000
    path = tmp_path / "sample.mcap"
    _write_sample(path, n=50)
    bag = PlaybackBag(path, topics=["/drone/odom", "/flight_plan/active_name"])
    assert set(bag.topics) == {"/drone/odom", "/flight_plan/active_name"}
    assert bag.topics["/flight_plan/active_name"].qos["durability"] == "transient_local"
    got = []
    ticks = []
    report = play(bag, PlayOptions(rate=50.0, start_offset=0.1, loop=False, clock_hz=100.0),
                  lambda t, d: got.append(t), ticks.append)
    # start offset 0.1 s skips the latched message (t=1 us) and the odometry before 0.1 s + 1 ms
    assert got == ["/drone/odom"] * 40
    assert report.published == {"/drone/odom": 40, "/flight_plan/active_name": 0}
    assert ticks == sorted(ticks) and ticks[0] >= bag.start_ns + 100_000_000 and ticks[-1] == bag.end_ns
    with pytest.raises(BagError, match="not in the bag: /nope"):
        PlaybackBag(path, topics=["/nope"])
    with pytest.raises(ValueError, match="rate"):
        PlayOptions(rate=0).validate()

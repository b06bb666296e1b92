"""/tf and /tf_static of the simulator (interfaces §2): map -> base_link -> camera_link -> camera_optical.

- in the core: the two dynamic transforms compose to the camera pose the simulator publishes, the optical frame
  is REP 103's (z along the optical axis, x right, y down);
- the tf2_msgs schema: rosbag2's layout, found installed and in the project's interface sources;
- over DDS: the simulator node's /tf and latched /tf_static, recorded by the recorder node (the static one
  published before the recorder started), decoded from the bag with rosbags and mcap-ros2-support; the recorded
  transforms compose to the recorded /camera/pose of the same stamp, and map -> base_link is /drone/ground_truth.
"""
from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from scipy.spatial.transform import Rotation

from conftest import ROOT, wait_until

from cinecopter_ros.bag.schema import DELIMITER, full_definition, msg_text, source_packages
from cinecopter_ros.profiles import load_profile
from cinecopter_ros.ros.stamps import stamp_nanoseconds
from cinecopter_ros.sim.reference_trajectories import Circle
from cinecopter_ros.sim.gimbal import zyx_matrix
from cinecopter_ros.sim.simulator import STATIC_TRANSFORMS, Simulator

CONFIG = ROOT / "config"


def _compose(parent_t, parent_q, child_t, child_q):
    R = Rotation.from_quat(parent_q)
    return np.asarray(parent_t) + R.apply(child_t), (R * Rotation.from_quat(child_q)).as_quat()


@pytest.mark.parametrize("drone", ["bebop2", "anafi"])
def test_transforms_compose_to_the_camera_pose_and_the_optical_frame_is_rep_103(drone):
    circle = Circle(radius=4.0, speed=3.0, ramp=2.0)  # a turn: the drone tilts
    sp, psi, _, _ = circle.at(0.0)
    sim = Simulator.from_dict(load_profile(drone).physical, home=sp.position, yaw=psi)
    rng = np.random.default_rng(3)
    worst, tilt = 0.0, 0.0
    for k in range(300):
        # a camera reference that turns, so the gimbal's relative rotation changes
        sim.set_camera_reference(zyx_matrix(0.7 + 0.3 * math.sin(0.05 * k), 0.3 + 0.1 * rng.standard_normal(), 0.0))
        sp, psi, rate, _ = circle.at(sim.time)
        sim.autopilot.submit_flat_setpoint(sp, sim.time)
        sim.autopilot.submit_setpoint_heading(psi, rate, sim.time)
        sim.step(0.01)
        tilt = max(tilt, math.acos(sim.state.rotation[2, 2]))
        (p0, c0, t0, q0), (p1, c1, t1, q1) = sim.transforms()
        assert (p0, c0, p1, c1) == ("map", "base_link", "base_link", "camera_link")
        np.testing.assert_allclose(t0, sim.state.position)
        pos, q = _compose(t0, q0, t1, q1)
        cam_pos, cam_q = sim.camera_pose()
        np.testing.assert_allclose(pos, cam_pos, atol=1e-12)
        worst = max(worst, (Rotation.from_quat(q).inv() * Rotation.from_quat(cam_q)).magnitude())
    assert worst < 1e-9
    assert tilt > math.radians(5.0)  # the body did tilt: the test saw attitude
    (parent, child, t, q), = STATIC_TRANSFORMS
    assert (parent, child) == ("camera_link", "camera_optical") and not np.any(t)
    R = Rotation.from_quat(q).as_matrix()  # columns: the optical axes in camera_link (FLU, x = optical axis)
    np.testing.assert_allclose(R[:, 2], [1, 0, 0], atol=1e-12)  # z forward = the optical axis
    np.testing.assert_allclose(R[:, 0], [0, -1, 0], atol=1e-12)  # x right
    np.testing.assert_allclose(R[:, 1], [0, 0, -1], atol=1e-12)  # y down


def test_tf2_msgs_schema_is_found_installed_and_in_the_sources():
    text = full_definition("tf2_msgs/msg/TFMessage")
    parts = text.split("\n" + DELIMITER + "\n")
    assert parts[0].strip() == "geometry_msgs/TransformStamped[] transforms"
    names = [p.split("\n", 1)[0][5:] for p in parts[1:]]
    assert names == ["geometry_msgs/TransformStamped", "geometry_msgs/Transform", "geometry_msgs/Quaternion",
                     "geometry_msgs/Vector3", "std_msgs/Header", "builtin_interfaces/Time"]
    sources = source_packages()
    assert set(sources) >= {"tf2_msgs", "cinecopter_msgs"}
    assert (sources["tf2_msgs"] / "msg" / "TFMessage.msg").read_text() == msg_text("tf2_msgs/msg/TFMessage")


def test_tf2_msgs_schema_from_the_sources_when_not_installed(monkeypatch, tmp_path):
    """A prefix without tf2_msgs (a checkout whose interfaces are not built): the sources still give the schema."""
    import cinecopter_ros.bag.schema as schema

    installed = full_definition("tf2_msgs/msg/TFMessage")
    view = tmp_path / "prefix" / "share"  # the venv's share/ without tf2_msgs, as symlinks
    view.mkdir(parents=True)
    for entry in (Path(sys.prefix) / "share").iterdir():
        if entry.name != "tf2_msgs":
            (view / entry.name).symlink_to(entry)
    monkeypatch.setattr(schema, "ament_prefixes", lambda: [view.parent])
    assert schema._find_interface_file("tf2_msgs/msg/TFMessage", ".msg").is_relative_to(schema.MSG_DEFS)
    assert full_definition("tf2_msgs/msg/TFMessage") == installed
    monkeypatch.setattr(schema, "source_packages", lambda: {})
    with pytest.raises(schema.UnknownMessageTypeError, match="tf2_msgs/msg/TFMessage"):
        full_definition("tf2_msgs/msg/TFMessage")


# --- over DDS: simulator node, recorder node, the bag ---------------------------------------------------------

def _node(start_node, name, module, *extra):
    return start_node(f"cinecopter_ros.nodes.{module}", "-r", f"__node:={name}",
                      "--params-file", str(CONFIG / f"{name}.yaml"), *extra)


@pytest.mark.graph
@pytest.mark.realtime  # waits on the wall clock for discovery more than it computes (0.6 of a core)
def test_simulator_publishes_tf_and_latched_tf_static_and_the_recorder_records_them(start_node, ros_client,
                                                                                    tmp_path):
    from tf2_msgs.msg import TFMessage
    from cinecopter_ros.ros.qos import LATCHED

    sim = _node(start_node, "simulator", "simulator", "-p", "home:=[2.0,1.0,3.0]", "-p", "home_yaw:=0.5",
                "-p", "drone:=anafi")
    static = ros_client.collect(TFMessage, "/tf_static", LATCHED, until=lambda m: m, timeout=30)
    assert static, sim.output()
    (tr,) = static[0].transforms
    assert (tr.header.frame_id, tr.child_frame_id) == ("camera_link", "camera_optical")
    time.sleep(1.0)  # /tf_static was published long before the recorder starts: it must still be recorded
    bag = tmp_path / "tf.mcap"
    rec = _node(start_node, "recorder", "recorder_node", "-p", f"output:={bag}", "-p", "overwrite:=true",
                "-p", "use_sim_time:=true")
    assert wait_until(lambda: any(i.node_name == "recorder"
                                  for i in ros_client.node.get_subscriptions_info_by_topic("/tf")) or
                      ros_client.spin_for(0.1), timeout=30), rec.output()
    ros_client.spin_for(2.0)
    assert rec.stop(timeout=20) == 0, rec.output()
    sim.stop()

    with AnyReader([bag]) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert conns["/tf"].msgtype == "tf2_msgs/msg/TFMessage"
        assert conns["/tf_static"].ext.offered_qos_profiles[0].durability.name == "TRANSIENT_LOCAL"
        tf, static_rec, cams, truth = {}, [], {}, {}
        wanted = [conns[t] for t in ("/tf", "/tf_static", "/camera/pose", "/drone/ground_truth")]
        for conn, _t, raw in reader.messages(connections=wanted):
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == "/tf_static":
                static_rec.append(msg)
            elif conn.topic == "/tf":
                frames = {(t.header.frame_id, t.child_frame_id): t for t in msg.transforms}
                tf[stamp_nanoseconds(msg.transforms[0].header.stamp)] = frames
            elif conn.topic == "/camera/pose":
                cams[stamp_nanoseconds(msg.header.stamp)] = msg.pose
            else:
                truth[stamp_nanoseconds(msg.header.stamp)] = msg.pose.pose
    assert len(static_rec) == 1 and static_rec[0].transforms[0].child_frame_id == "camera_optical"
    common = sorted(set(tf) & set(cams))
    assert len(common) > 20, (len(tf), len(cams))
    worst_p = worst_q = 0.0
    for stamp in common:
        body = tf[stamp][("map", "base_link")].transform
        mount = tf[stamp][("base_link", "camera_link")].transform
        vec = lambda v: [v.x, v.y, v.z]  # noqa: E731
        quat = lambda q: [q.x, q.y, q.z, q.w]  # noqa: E731
        p, q = _compose(vec(body.translation), quat(body.rotation), vec(mount.translation), quat(mount.rotation))
        cam = cams[stamp]
        worst_p = max(worst_p, float(np.linalg.norm(p - vec(cam.position))))
        worst_q = max(worst_q, (Rotation.from_quat(q).inv() * Rotation.from_quat(quat(cam.orientation))).magnitude())
    assert worst_p < 1e-9 and worst_q < 1e-6, (worst_p, worst_q)
    # map -> base_link is the true pose (/drone/ground_truth), not the estimate (/drone/odom)
    for stamp in common:
        body, true = tf[stamp][("map", "base_link")].transform, truth[stamp]
        assert vec(body.translation) == vec(true.position) and quat(body.rotation) == quat(true.orientation)
    assert abs(body.translation.x - 2.0) < 0.2 and abs(body.translation.z - 3.0) < 0.2  # hovering at home
    with open(bag, "rb") as f:
        counts = {}
        for _s, ch, _m, dec in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                topics=["/tf", "/tf_static"]):
            counts[ch.topic] = counts.get(ch.topic, 0) + 1
            assert all(t.header.frame_id in ("map", "base_link", "camera_link") for t in dec.transforms)
    assert counts["/tf_static"] == 1 and counts["/tf"] == len(tf)

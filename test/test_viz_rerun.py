"""`cinecopter view`: the .rrd of the committed example-1 bag, read back with rerun's own RRD reader, holds the plan,
the flown motion and the time series with the bag's sample counts, times and values; bad bags exit 1 naming why."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rerun.chunk import RrdReader

from cinecopter_ros.bag.info import read_info
from cinecopter_ros.bag.writer import BagWriter
from cinecopter_ros.cli.main import main
from cinecopter_ros.viz.flight_data import REQUIRED_TOPICS, FlightBagError
from cinecopter_ros.viz.rerun_view import write_rrd

from conftest import ROOT, cli_on_a_copy
BAG = ROOT / "bags" / "example1.mcap"


def copy_topics(src: Path, dst: Path, keep) -> dict:
    """A bag with only the topics for which keep(topic) is true (same bytes, times and QoS); returns counts."""
    info = {t.name: t for t in read_info(src).topics}
    w = BagWriter(dst)
    channels, counts = {}, {}
    with open(src, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
            if not keep(channel.topic):
                continue
            if channel.topic not in channels:
                t = info[channel.topic]
                # the bag's own schema: its messages were written with that definition, not today's
                channels[channel.topic] = w.add_topic(channel.topic, t.type,
                                                      offered_qos_profiles=t.offered_qos_profiles,
                                                      definition=schema.data.decode())
            w.write(channels[channel.topic], message.data, message.log_time)
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    w.close()
    return counts


def read_rrd(path: Path) -> dict:
    """entity path -> {"static": {component: values}, "time": ns array, component: list of rows}."""
    out: dict = {}
    for chunk in RrdReader(path).stream().to_chunks():
        batch = chunk.to_record_batch()
        entry = out.setdefault(str(chunk.entity_path), {"static": {}, "time": np.zeros(0, dtype=np.int64)})
        names = [n for n in batch.schema.names if not n.startswith("rerun.")]
        if chunk.is_static:
            for n in names:
                entry["static"][n] = batch.column(n).to_pylist()[-1]
            continue
        if "sim_time" in names:
            t = batch.column("sim_time").cast("int64").to_numpy()
            entry["time"] = np.concatenate([entry["time"], t])
        for n in names:
            if n not in ("sim_time", "log_time"):
                entry.setdefault(n, []).extend(batch.column(n).to_pylist())
    return out


#: the topics whose values the tests compare with the recording
CHECKED_TOPICS = ["/flight_plan/active", "/trajectory/active", "/drone/ground_truth", "/camera/pose", "/camera/zoom",
                  "/mission/flat_setpoint", "/rosout"]


@pytest.fixture(scope="module")
def bag_messages():
    """Independent decode of the committed bag (mcap-ros2-support): header stamps and values per topic."""
    start = read_info(BAG).start_ns
    got: dict = {}
    with open(BAG, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _s, ch, m, msg in reader.iter_decoded_messages(topics=CHECKED_TOPICS, log_time_order=True):
            got.setdefault(ch.topic, []).append((m.log_time - start, msg))
    return got


@pytest.fixture(scope="module")
def view_cli(tmp_path_factory):
    """`cinecopter view BAG` on a copy of the committed bag, without -o: (its directory, the CompletedProcess)."""
    return cli_on_a_copy(tmp_path_factory, "view", BAG, "flight.mcap")


@pytest.fixture(scope="module")
def rrd(view_cli):
    """The recording of the committed bag, read back (written once per module)."""
    return read_rrd(view_cli[0] / "flight.rrd")


def _stamp(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def test_rrd_has_the_scene_and_the_time_series(rrd):
    expected = {"/world/plan/corridors", "/world/plan/spheres", "/world/plan/waypoints", "/world/plan/poi",
                "/world/trajectory/planned", "/world/trajectory/flown", "/world/drone", "/world/camera",
                "/world/camera/frustum", "/world/reference", "/plots/speed/reference", "/plots/speed/flown",
                "/plots/speed/limit", "/plots/acceleration/reference", "/plots/acceleration/bound",
                "/plots/jerk/reference", "/plots/jerk/bound", "/plots/snap/reference", "/plots/snap/bound",
                "/plots/camera/yaw/flown", "/plots/camera/yaw/reference", "/plots/camera/pitch/flown",
                "/plots/camera/roll/reference", "/plots/camera/zoom/flown", "/plots/camera/zoom/reference",
                "/plots/errors/tracking_m", "/plots/errors/framing_deg", "/plots/errors/poi_framing_deg", "/log"}
    assert expected <= set(rrd), sorted(expected - set(rrd))


def test_plan_geometry_matches_the_flight_plan_message(rrd, bag_messages):
    plan = bag_messages["/flight_plan/active"][-1][1]
    wp = np.array([[w.position.x, w.position.y, w.position.z] for w in plan.waypoints])
    corridors = rrd["/world/plan/corridors"]["static"]
    np.testing.assert_allclose(corridors["Cylinders3D:radii"], [s.corridor_radius for s in plan.segments])
    np.testing.assert_allclose(corridors["Cylinders3D:lengths"], np.linalg.norm(np.diff(wp, axis=0), axis=1),
                               rtol=1e-6)
    np.testing.assert_allclose(corridors["Cylinders3D:centers"], (wp[:-1] + wp[1:]) / 2, atol=1e-6)
    # each cylinder's axis (its local z turned by the quaternion) runs along its leg
    from scipy.spatial.transform import Rotation
    axes = Rotation.from_quat(corridors["Cylinders3D:quaternions"]).apply([0, 0, 1])
    legs = np.diff(wp, axis=0)
    np.testing.assert_allclose(axes, legs / np.linalg.norm(legs, axis=1)[:, None], atol=1e-6)
    spheres = rrd["/world/plan/spheres"]["static"]
    want = [w for w in plan.waypoints if w.prepared_type == "sphere"]
    assert len(want) == 2
    np.testing.assert_allclose(np.array(spheres["Ellipsoids3D:half_sizes"])[:, 0], [w.prepared_radius for w in want])
    np.testing.assert_allclose(rrd["/world/plan/poi"]["static"]["Points3D:positions"], [[16.0, -6.0, 1.0]])


def test_drone_and_camera_poses_over_simulation_time(rrd, bag_messages):
    odom = bag_messages["/drone/ground_truth"]  # the view draws the true drone, not the autopilot's estimate
    drone = rrd["/world/drone"]
    assert len(drone["time"]) == len(odom) == read_info(BAG).topics[[t.name for t in read_info(BAG).topics].index(
        "/drone/ground_truth")].count
    np.testing.assert_array_equal(np.sort(drone["time"]), sorted(_stamp(m) for _, m in odom))
    first = min(odom, key=lambda x: _stamp(x[1]))[1].pose.pose.position
    order = np.argsort(drone["time"], kind="stable")
    np.testing.assert_allclose(drone["Transform3D:translation"][order[0]][0], [first.x, first.y, first.z], atol=1e-5)
    assert len(rrd["/world/camera"]["time"]) == len(bag_messages["/camera/pose"])
    zoom = [m.data for _, m in bag_messages["/camera/zoom"]]
    frustum = rrd["/world/camera/frustum"]
    # one focal length per zoom sample, plus the first zoom at the first camera pose (the frustum exists from then)
    assert len(frustum["time"]) == len(zoom) + 1
    assert frustum["time"].min() == min(_stamp(m) for _, m in bag_messages["/camera/pose"])
    # the focal length follows the zoom (column-major 3x3: element 0 is fx)
    from cinecopter_ros.viz.lens import RESOLUTION, horizontal_fov_deg
    f0 = RESOLUTION[0] / 2 / np.tan(np.radians(horizontal_fov_deg("bebop2")) / 2)
    fx = np.array([row[0][0] for row in frustum["Pinhole:image_from_camera"]])
    np.testing.assert_allclose(np.sort(fx / f0), np.sort(zoom + zoom[:1]), rtol=1e-5)
    assert max(zoom) > 1.4  # the vertigo leg zooms in


def test_series_carry_the_bag_values(rrd, bag_messages):
    sp = bag_messages["/mission/flat_setpoint"]
    speed = rrd["/plots/speed/reference"]
    assert len(speed["time"]) == len(sp)
    v = sorted((_stamp(m), np.linalg.norm([m.velocity.x, m.velocity.y, m.velocity.z])) for _, m in sp)
    np.testing.assert_allclose(np.array(speed["Scalars:scalars"])[np.argsort(speed["time"], kind="stable"), 0],
                               [x[1] for x in v], rtol=1e-9)
    traj = bag_messages["/trajectory/active"][-1][1]
    limits = {row[0] for row in rrd["/plots/speed/limit"]["Scalars:scalars"]}
    assert limits == set(traj.max_speed_per_segment) == {2.0}
    assert {row[0] for row in rrd["/plots/acceleration/bound"]["Scalars:scalars"]} == {traj.max_acceleration}
    acc = max(row[0] for row in rrd["/plots/acceleration/reference"]["Scalars:scalars"])
    assert 0.5 < acc <= traj.max_acceleration + 1e-9
    # tracking error samples: the same matching as summary.py
    from cinecopter_ros.mission.summary import flight_summary
    s = flight_summary(BAG)
    tracking = np.array(rrd["/plots/errors/tracking_m"]["Scalars:scalars"])[:, 0]
    assert tracking.size == s["matched_samples"]
    assert tracking.max() == pytest.approx(s["max_position_error_m"], rel=1e-12)
    levels = rrd["/log"]["TextLog:level"]
    assert len(levels) >= len(bag_messages["/rosout"])


def test_view_cli_writes_next_to_the_bag_by_default(view_cli, rrd):
    bag_dir, done = view_cli
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == str(bag_dir / "flight.rrd")
    assert (bag_dir / "flight.rrd").stat().st_size > 100_000
    assert "/world/drone" in rrd


def test_truncated_bag_exits_1_and_says_so(tmp_path, capsys):
    bad = tmp_path / "cut.mcap"
    bad.write_bytes(BAG.read_bytes()[: BAG.stat().st_size // 2])
    assert main(["view", str(bad), "-o", str(tmp_path / "cut.rrd")]) == 1
    err = capsys.readouterr().err
    assert "truncated" in err and "cinecopter bag recover" in err
    assert not (tmp_path / "cut.rrd").exists()
    assert main(["view", str(tmp_path / "nothing.mcap")]) == 1
    assert "no such file" in capsys.readouterr().err


def test_bag_without_the_flight_topics_names_them(tmp_path, capsys):
    partial = tmp_path / "partial.mcap"
    counts = copy_topics(BAG, partial, lambda t: t not in ("/trajectory/active", "/drone/odom"))
    assert counts["/mission/flat_setpoint"] > 1000
    with pytest.raises(FlightBagError, match="/trajectory/active, /drone/odom"):
        write_rrd(partial, tmp_path / "p.rrd")
    assert main(["view", str(partial)]) == 1
    err = capsys.readouterr().err
    assert "/trajectory/active" in err and "/drone/odom" in err and "/flight_plan/active" not in err.split("needs")[0]
    assert set(REQUIRED_TOPICS) >= {"/trajectory/active", "/drone/odom"}


def test_bag_without_camera_topics_still_views(tmp_path):
    no_camera = tmp_path / "nocam.mcap"
    copy_topics(BAG, no_camera, lambda t: not t.startswith("/camera/"))
    got = read_rrd(write_rrd(no_camera, tmp_path / "nocam.rrd"))
    assert "/world/drone" in got and "/world/camera" not in got and "/plots/errors/framing_deg" not in got

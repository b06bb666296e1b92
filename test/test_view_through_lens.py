"""The view through the lens: the pinhole (viz/lens.py) agrees with the metrics module's independent geometry, and
the report's contact sheet shows the committed example-1 flight's point of interest where the camera points."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cinecopter_ros.viz import lens, metrics
from cinecopter_ros.viz.contact_sheet import frame_times, frames, plot_contact_sheet
from cinecopter_ros.viz.flight_data import load_flight

ROOT = Path(__file__).resolve().parents[1]
BAG = ROOT / "bags" / "example1.mcap"


def test_pinhole_geometry():
    rng = np.random.default_rng(7)
    for _ in range(20):
        pos, quat = rng.normal(size=3) * 5, Rotation.random(random_state=rng).as_quat()
        hfov, zoom = rng.uniform(40, 120), rng.uniform(1, 3)
        axis = Rotation.from_quat(quat).apply([1.0, 0.0, 0.0])   # FLU x = optical axis
        left = Rotation.from_quat(quat).apply([1.0, np.tan(np.radians(hfov) / 2) / zoom, 0.0])  # +y = left
        up = Rotation.from_quat(quat).apply([1.0, 0.0, 0.3 * np.tan(np.radians(hfov) / 2) / zoom * 9 / 16])
        uv, seen = lens.project(np.array([pos + 3 * axis, pos + 2 * left, pos + up, pos - axis]), pos, quat, zoom,
                                hfov)
        w, h = lens.RESOLUTION
        np.testing.assert_allclose(uv[0], [w / 2, h / 2], atol=1e-6)          # on the axis: the centre
        np.testing.assert_allclose(uv[1], [0.0, h / 2], atol=1e-6)            # at hfov/2 (zoomed) to the left: u = 0
        assert uv[2][1] < h / 2 and abs(uv[2][0] - w / 2) < 1e-6               # above the axis: a smaller row
        assert list(seen[[0, 2, 3]]) == [True, True, False]                    # behind the lens: not seen
    k = lens.intrinsics([1.0, 2.0], 90.0)
    np.testing.assert_allclose(k[:, 0, 0], [960.0, 1920.0])


def test_profile_field_of_view_or_the_nominal_one():
    assert lens.horizontal_fov_deg(None) == lens.NOMINAL_HFOV_DEG
    assert lens.horizontal_fov_deg("no-such-drone") == lens.NOMINAL_HFOV_DEG
    assert 0 < lens.horizontal_fov_deg("bebop2") < 180


@pytest.fixture(scope="module")
def flight():
    return load_flight(BAG)


def test_contact_sheet_frames_the_poi_as_the_metrics_measure(flight, tmp_path):
    hfov = lens.horizontal_fov_deg(flight.drone)
    shots = plot_contact_sheet(flight, tmp_path / "sheet.png")
    assert (tmp_path / "sheet.png").stat().st_size > 20000
    t = frame_times(flight)
    assert len(shots) == len(t) and 2 <= len(shots) <= 16 and np.all(np.diff(t) >= 2.0 - 1e-9)
    # the frames' zoom follows /camera/zoom (example 1's vertigo leg zooms in)
    assert shots[0].zoom == pytest.approx(1.0, abs=0.01) and shots[-1].zoom > 1.4
    # where the POI lands in the frame against the metrics' angle between the optical axis and the POI
    te, err = metrics.poi_framing_errors(flight)
    checked = 0
    for shot in shots:
        k = np.searchsorted(te, shot.t)
        if k >= len(te) or abs(te[k] - shot.t) > 0.05 or shot.poi_in_frame == 0:
            continue
        f = lens.intrinsics(shot.zoom, hfov)[0, 0, 0]
        offset = np.linalg.norm(shot.poi_pixels[0] - np.array(lens.RESOLUTION) / 2)
        np.testing.assert_allclose(np.arctan(offset / f), err[k], atol=np.radians(1.0))
        checked += 1
    assert checked >= 3, checked


def test_frames_of_a_flight_without_camera_are_empty(flight):
    from dataclasses import replace
    from cinecopter_ros.viz.flight_data import TimeSeries
    bare = replace(flight, camera_pose=TimeSeries(np.zeros(0), {"pos": np.zeros((0, 3)), "quat": np.zeros((0, 4))}))
    assert frames(bare, 80.0) == []


def _with_subject(src: Path, dst: Path, ahead_m: float = 10.0) -> int:
    """``src`` plus /targets/walker/pose: a subject 10 m along the optical axis of each camera pose (stamped as
    it), every 5th pose NaN as a tracker may send; returns the number of finite poses."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from geometry_msgs.msg import PoseStamped
    from rclpy.serialization import serialize_message

    from cinecopter_ros.bag.info import read_info
    from cinecopter_ros.bag.writer import BagWriter

    info = {t.name: t for t in read_info(src).topics}
    w = BagWriter(dst)
    channels, finite, poses = {}, 0, 0
    subject = w.add_topic("/targets/walker/pose", "geometry_msgs/msg/PoseStamped")
    with open(src, "rb") as f:
        for schema, channel, message, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                log_time_order=True):
            if channel.topic not in channels:
                t = info[channel.topic]
                channels[channel.topic] = w.add_topic(channel.topic, t.type, offered_qos_profiles=t.offered_qos_profiles,
                                                      definition=schema.data.decode())
            w.write(channels[channel.topic], message.data, message.log_time)
            if channel.topic == "/camera/pose":
                q, p = msg.pose.orientation, msg.pose.position
                at = np.array([p.x, p.y, p.z]) + ahead_m * Rotation.from_quat([q.x, q.y, q.z, q.w]).apply([1, 0, 0])
                poses += 1
                if poses % 5 == 0:
                    at = np.array([np.nan, at[1], at[2]])
                else:
                    finite += 1
                m = PoseStamped()
                m.header.stamp.sec, m.header.stamp.nanosec = msg.header.stamp.sec, msg.header.stamp.nanosec
                m.header.frame_id = "map"
                m.pose.position.x, m.pose.position.y, m.pose.position.z = map(float, at)
                m.pose.orientation.w = 1.0
                w.write(subject, serialize_message(m), message.log_time)
    w.close()
    return finite


@pytest.mark.slow
def test_a_moving_subject_is_drawn_in_the_rrd_and_through_the_lens(tmp_path):
    from test_viz_rerun import read_rrd

    from cinecopter_ros.viz.rerun_view import write_rrd

    bag = tmp_path / "subject.mcap"
    finite = _with_subject(BAG, bag)
    data = load_flight(bag)
    track = data.subjects["walker"]
    assert len(track) > finite > 0.7 * len(track)
    rrd = read_rrd(write_rrd(bag, tmp_path / "subject.rrd"))
    entity = rrd["/world/subjects/walker"] if "/world/subjects/walker" in rrd else rrd["world/subjects/walker"]
    assert entity["time"].size == finite  # a NaN pose is not a position
    shots = frames(data, lens.horizontal_fov_deg(data.drone))
    w, h = lens.RESOLUTION
    seen = [f.subject_pixels["walker"] for f in shots if "walker" in f.subject_pixels]
    assert len(seen) >= len(shots) - 1  # (a frame may fall just after a NaN: the last finite pose, 20 ms old)
    np.testing.assert_allclose(seen, [(w / 2, h / 2)] * len(seen), atol=15.0)  # on the axis: the frame's centre
    plot_contact_sheet(data, tmp_path / "sheet.png")
    assert (tmp_path / "sheet.png").stat().st_size > 10_000

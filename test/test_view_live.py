"""`cinecopter view --live`: the committed example-1 bag replayed onto a private graph (`bag play`, real DDS) is
streamed by the live view into an .rrd (a file sink, no GUI) holding the same scene as the bag's view: the plan,
the drone and camera poses, the pinhole whose focal length follows the zoom, the time series, a moving subject."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest

from conftest import ROOT
from test_viz_rerun import read_rrd

BAG = ROOT / "bags" / "example1.mcap"


@pytest.mark.graph  # starts DDS processes: not in scripts/test --fast
def test_live_view_streams_the_replayed_flight(tmp_path, ros_domain):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from cinecopter_ros.viz import lens

    from test_view_through_lens import _with_subject

    out = tmp_path / "live.rrd"
    # the committed flight plus a subject (/targets/walker/pose): the live view finds the subject's topic itself
    played = tmp_path / "with_subject.mcap"
    finite = _with_subject(BAG, played)
    env = dict(os.environ)
    view = subprocess.Popen([sys.executable, "-m", "cinecopter_ros.cli.main", "view", "--live", "-o", str(out),
                             "--duration", "60", "--json"], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        time.sleep(3.0)  # the viewer's subscriptions exist; the player waits for them too
        # twice as fast as it was flown (the viewer keeps up: every message of the bag arrived in 4 of 4 runs, one
        # of them beside two CPU burners); 10 s off the suite
        play = subprocess.run([sys.executable, "-m", "cinecopter_ros.cli.main", "bag", "play", str(played), "--rate",
                               "2", "--wait-for-subscribers", "10"], cwd=ROOT, env=env, capture_output=True,
                              text=True, timeout=120)
        assert play.returncode == 0, play.stderr
        time.sleep(1.0)
        view.terminate()  # Ctrl-C / SIGTERM: the stream is flushed and the file complete
        stdout, stderr = view.communicate(timeout=60)
    finally:
        if view.poll() is None:
            view.kill()
    assert view.returncode == 0, stderr
    report = json.loads(stdout)
    counts = report["messages"]
    with open(BAG, "rb") as f:
        bag = {}
        for _s, ch, _m, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                topics=["/drone/odom", "/camera/pose", "/camera/zoom"]):
            bag.setdefault(ch.topic, []).append(msg)
    print("streamed:", counts, "not shown:", report["not_shown"])
    # reliable topics over a local graph; a reader that falls behind the player's history (KEEP_LAST, as recorded)
    # may miss a few samples on a loaded machine, never more than a tenth
    for topic in ("/drone/odom", "/camera/pose", "/camera/zoom"):
        assert 0.9 * len(bag[topic]) <= counts.get(topic, 0) <= len(bag[topic]), (topic, counts.get(topic))
    assert counts.get("/flight_plan/active") == 1 and counts.get("/trajectory/path") == 1

    rrd = read_rrd(out)
    for entity in ("/world/plan/corridors", "/world/plan/waypoints", "/world/plan/poi", "/world/ground",
                   "/world/trajectory/planned", "/world/trajectory/flown", "/world/drone", "/world/camera",
                   "/world/camera/frustum", "/plots/speed/flown", "/plots/speed/reference",
                   "/plots/camera/zoom/flown", "/plots/camera/yaw/flown"):
        assert entity in rrd, (entity, sorted(rrd))
    assert len(rrd["/world/drone"]["time"]) == counts["/drone/odom"]   # one pose per message received
    stamps = {m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in bag["/camera/pose"]}
    live_t = rrd["/world/camera"]["time"]
    assert len(live_t) == counts["/camera/pose"] and set(live_t.tolist()) <= stamps   # on the bag's sim time
    # the pinhole's focal length follows the zoom, with the profile's field of view
    f0 = lens.focal_px(lens.horizontal_fov_deg("bebop2"))
    fx = np.array([np.asarray(k).reshape(-1)[0] for k in rrd["/world/camera/frustum"]["Pinhole:image_from_camera"]])
    zooms = np.array([m.data for m in bag["/camera/zoom"]])
    assert len(fx) == counts["/camera/zoom"] + 1   # each zoom received, and zoom 1 at the first camera pose
    # every focal length is z·f₀ for a zoom of the bag, and the zoom-in of the vertigo leg is there
    assert np.all(np.min(np.abs(fx[:, None] / f0 - np.append(zooms, 1.0)[None, :]), axis=1) < 1e-5)
    assert fx.max() / f0 > 1.4
    # the subject, drawn at each finite pose received (every 5th pose of the bag is NaN: not drawn)
    poses = len(bag["/camera/pose"])
    assert 0.9 * poses <= counts.get("/targets/walker/pose", 0) <= poses
    assert 0.85 * finite <= len(rrd["/world/subjects/walker"]["time"]) <= finite


def test_view_needs_a_bag_or_live_not_both(capsys):
    from cinecopter_ros.cli.main import main
    assert main(["view"]) == 2 and "--live" in capsys.readouterr().err
    assert main(["view", str(BAG), "--live"]) == 2 and "not both" in capsys.readouterr().err

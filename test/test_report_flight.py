"""`cinecopter report`: plots and a one-page report of the committed example-1 bag with the numbers of summary.py,
the planner's margins from the Trajectory message, measured margins, errors and what the log flagged."""
from __future__ import annotations

import base64
import re

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from cinecopter_ros.cli.main import main
from cinecopter_ros.mission.summary import flight_summary
from cinecopter_ros.viz import metrics
from cinecopter_ros.viz.flight_data import load_flight
from cinecopter_ros.viz.report import CONTACT_SHEET, PLOTS, _fmt

from conftest import ROOT, cli_on_a_copy
BAG = ROOT / "bags" / "example1.mcap"
PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def report_cli(tmp_path_factory):
    """`cinecopter report BAG` on a copy of the committed bag, without -o: (its directory, the CompletedProcess)."""
    return cli_on_a_copy(tmp_path_factory, "report", BAG, "f.mcap")


@pytest.fixture(scope="module")
def report(report_cli):
    """The report page of the committed bag (written once per module: the plots take seconds)."""
    page = report_cli[0] / "f.report" / "report.html"
    return page, (page.parent / "report.md").read_text(encoding="utf-8"), page.read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def flight():
    return load_flight(BAG)


@pytest.fixture(scope="module")
def trajectory_msg():
    with open(BAG, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [m for _s, _c, _m, m in reader.iter_decoded_messages(topics=["/trajectory/active"])][-1]


def _md_table_value(md: str, key: str) -> str:
    m = re.search(r"^\| " + re.escape(key) + r" \| ([^|]+) \|", md, re.MULTILINE)
    assert m, f"no row {key!r} in the report"
    return m.group(1).strip()


def test_plots_are_png_images_of_a_sensible_size(report):
    page, _md, _html = report
    for name in PLOTS:
        data = (page.parent / name).read_bytes()
        assert data[:8] == PNG, name
        width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
        assert width >= 700 and height >= 250, (name, width, height)
        assert len(data) > 15_000, name  # an empty axes PNG is about 10 kB


def test_report_has_the_numbers_of_summary_py(report):
    _page, md, _html = report
    s = flight_summary(BAG)
    for key, value in s.items():
        assert _md_table_value(md, key) == _fmt(value, 6), key
    # the committed bag flies on the default sensor model and mismatch: the tracking acceptance of example 1 there
    assert s["matched_samples"] > 500 and s["max_position_error_m"] < 0.15
    assert _md_table_value(md, "trajectory duration (s)") == _fmt(s["trajectory_duration_s"])


def test_report_has_the_planner_margins_of_the_trajectory_message(report, trajectory_msg):
    _page, md, _html = report
    assert len(trajectory_msg.margin_names) >= 10
    for name, value in zip(trajectory_msg.margin_names, trajectory_msg.margin_values):
        assert _md_table_value(md, name) == _fmt(value), name


def test_measured_margins_are_satisfied_and_agree_with_the_planner(report, flight):
    _page, md, _html = report
    data = flight
    measured = metrics.measured_margins(data)
    planner = metrics.planner_margins(data.trajectory)
    for key in ("speed (reference)", "acceleration (reference)", "jerk (reference)", "snap (reference)",
                "corridor (reference)", "corridor (flown)", "sphere w1 (flown)", "sphere w2 (flown)"):
        assert measured[key] >= -1e-6, (key, measured[key])
        assert _md_table_value(md, key) == _fmt(measured[key])
    # the reference samples the planned trajectory: its acceleration margin is no smaller than the planner's grid's
    assert measured["acceleration (reference)"] == pytest.approx(planner["acceleration/grid"], abs=0.02)
    # the measured speed margin cannot beat the exact (control-point) bound of the B-spline by more than sampling
    assert measured["speed (reference)"] >= planner["speed/control_points"] - 1e-6
    assert "VIOLATED" not in md


def test_errors_and_flags(report, flight):
    _page, md, _html = report
    data = flight
    _t, tracking = metrics.tracking_errors(data)
    row = next(line for line in md.splitlines() if line.startswith("| tracking"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[2] == str(tracking.size) and cells[3] == _fmt(tracking.max())
    _t, framing = metrics.framing_errors(data)
    assert framing.size > 500 and np.degrees(framing).max() < 5.0  # the gimbal holds its reference closely
    _t, poi = metrics.poi_framing_errors(data)
    assert poi.size > 300  # legs 2 and 3 look at the subject
    # every autopilot failsafe interval is flagged with where it lies; one that ends before the first reference
    # (the hover while the plan is prepared) is "before the mission"
    t0, _t1 = metrics.mission_window(data)
    intervals = metrics.failsafe_intervals(data)
    assert intervals, "the committed flight hovers on the stale-setpoint failsafe until its mission starts"
    for iv in intervals:
        assert f"{iv['message']} from {iv['start']:.2f} s to {iv['end']:.2f} s ({iv['when']})" in md
        if iv["end"] < t0:
            assert iv["when"] == "before the mission"
    warnings = [e for e in data.log if e["level"] >= 30]
    for e in warnings:
        assert e["msg"].replace("|", "\\|") in md


def test_html_is_one_self_contained_page(report):
    page, _md, html = report
    assert html.startswith("<!DOCTYPE html>")
    images = re.findall(r'src="data:image/png;base64,([^"]+)"', html)
    assert len(images) == len(PLOTS) + 1  # the plots and the contact sheet
    assert base64.b64decode(images[-1]) == (page.parent / CONTACT_SHEET).read_bytes()
    assert base64.b64decode(images[0]) == (page.parent / PLOTS[0]).read_bytes()
    assert "max_position_error_m" in html and "acceleration/grid" in html


def test_report_cli_default_dir_and_bad_bags(report_cli, tmp_path, capsys):
    bag_dir, done = report_cli
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == str(bag_dir / "f.report" / "report.html")
    assert (bag_dir / "f.report" / "report.md").exists()
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not an mcap file at all" * 10)
    assert main(["report", str(bad)]) == 1
    assert "not an MCAP file" in capsys.readouterr().err


def _fields(value):
    """A decoded message as plain data (field name -> value, sequences as lists), whichever decoder made it."""
    if hasattr(value, "__slots__"):
        return {name: _fields(getattr(value, name)) for name in value.__slots__}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_fields(v) for v in value]
    if isinstance(value, memoryview):  # mcap-ros2's primitive arrays
        return value.tolist()
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    return value


def test_the_products_bag_decoder_reads_what_the_independent_reader_reads():
    """Summaries and reports decode with mcap-ros2-support-fast; every message of the recorded flight, on every
    topic, decodes to the same fields and values with mcap-ros2 (NaN equal to NaN)."""
    from mcap_ros2_support_fast import DecoderFactory as ProductDecoders

    ours, reference, topics = ProductDecoders(), DecoderFactory(), set()
    with open(BAG, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            a = ours.decoder_for(channel.message_encoding, schema)(message.data)
            b = reference.decoder_for(channel.message_encoding, schema)(message.data)
            fa, fb = _fields(a), _fields(b)
            if fa != fb:  # NaN fields compare unequal to themselves: compare them as text
                assert repr(fa) == repr(fb), (channel.topic, fa, fb)
            topics.add(channel.topic)
    assert {"/mission/flat_setpoint", "/drone/odom", "/camera/pose", "/diagnostics"} <= topics, topics

"""load/save round trip in YAML and JSON: load(save(load(t))) == load(t), save(load(save(p))) == save(p)."""
from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from cinecopter_ros.flightplan import load, load_file, save, save_file
from cinecopter_ros.flightplan.model import Poi, Ramp, Tangent

ROOT = Path(__file__).resolve().parents[1]
PLANS = sorted((ROOT / "config" / "plans").glob("*.yaml"))

FORMS = """
format: cinecopter/flight-plan/v1
name: forms
drone: anafi
limits: {max_jerk: 0.4}
start_camera: {zoom: 1.5}
waypoints:
  - position: [0, 0, 2]
    type: stop
  - position: [10, 0, 2]
    type: lock
    segment:
      speed: 2
      corridor_radius: 1.5
      camera: {yaw: tangent, pitch: {tangent: {offset: 0}}, roll: {plane: {max_roll: 15, gain: 0.05}}}
  - position: [20, 5, 3]
    type: sphere
    radius: 2
    segment:
      speed: 2.5
      corridor_radius: 1
      camera: {yaw: {tangent: {}}, pitch: {poi: {point: [5, 5, 0], offset: -5}}, zoom: {ramp: {target: 2}}}
  - position: [30, 5, 3]
    type: stop
    segment:
      speed: 1
      corridor_radius: 1
      camera: {yaw: {poi: {point: [5, 5, 0]}}, zoom: {vertigo: {point: [5, 5, 0]}}, roll: {ramp: {target: 0, rate: 3}}}
  - position: [30, 5, 3]
    type: stop
    segment: {hold: 4, camera: {}}
"""


@pytest.mark.parametrize("fmt", ["yaml", "json"])
@pytest.mark.parametrize("path", PLANS + [None], ids=[p.stem for p in PLANS] + ["forms"])
def test_round_trip(path, fmt):
    text = path.read_text() if path is not None else FORMS
    p = load(text)
    saved = save(p, fmt)
    assert load(saved) == p
    assert save(load(saved), fmt) == saved
    # the saved document is the same data as the source document (comments and flow style aside)
    assert (json.loads(saved) if fmt == "json" else yaml.safe_load(saved)) == yaml.safe_load(text)


def test_short_forms_are_kept():
    p = load(FORMS)
    c1, c2, c3 = (p.waypoints[i].segment.camera for i in (1, 2, 3))
    assert c1.yaw == Tangent(bare=True) and c1.yaw.to_obj() == "tangent"
    assert c1.pitch == Tangent(offset=0) and c1.pitch.to_obj() == {"tangent": {"offset": 0}}
    assert c2.yaw.to_obj() == {"tangent": {}} and c2.yaw.effective_offset == 0.0
    assert c2.pitch == Poi(point=(5, 5, 0), offset=-5)
    assert c3.yaw.to_obj() == {"poi": {"point": [5, 5, 0]}}
    assert c2.zoom == Ramp(target=2) and c2.zoom.to_obj() == {"ramp": {"target": 2}}
    assert p.waypoints[4].segment.camera.to_obj() == {}
    assert isinstance(p.waypoints[1].segment.speed, int)  # ints stay ints
    assert p.frame is None and p.effective_frame == "map"
    assert p.limits.to_obj() == {"max_jerk": 0.4}
    assert p.start_camera.to_obj() == {"zoom": 1.5} and p.effective_start_camera().effective("yaw") == 0.0


def test_yaml_flow_style_document_is_yaml():
    text = json.dumps(yaml.safe_load(FORMS)).replace('"', "")  # {format: cinecopter/flight-plan/v1, ...}
    assert not text.lstrip().startswith('{"')
    assert load(text) == load(FORMS)


def test_save_file_and_load_file(tmp_path):
    p = load(FORMS)
    for name in ("plan.yaml", "plan.json"):
        save_file(p, tmp_path / name)
        assert load_file(tmp_path / name) == p
    assert (tmp_path / "plan.json").read_text().lstrip().startswith("{")

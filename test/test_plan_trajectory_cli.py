"""`cinecopter plan trajectory FILE --json OUT`: the contract's document, checked against the trajectory itself."""
from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest
import yaml

from conftest import ROOT, run_cli


def plan_trajectory(*args: str) -> subprocess.CompletedProcess:
    return run_cli("plan", "trajectory", *args)


def test_bspline_json_follows_the_contract(tmp_path):
    out = tmp_path / "traj.json"
    result = plan_trajectory(str(ROOT / "config/plans/example1.yaml"), "--backend", "bspline", "--dt", "0.1",
                             "--json", str(out))
    assert result.returncode == 0, result.stderr
    assert "s, solved in" in result.stdout
    doc = json.loads(out.read_text())
    assert {"backend", "fallback", "guarantee", "dense_excess", "duration_s", "solve_time_s", "limits",
            "samples"} <= set(doc)
    assert doc["backend"] == "bspline" and doc["fallback"] is False and doc["guarantee"] == "exact"
    assert doc["dense_excess"] == {"speed": 0.0, "acceleration": 0.0, "jerk": 0.0, "corridor": 0.0}
    T, samples = doc["duration_s"], doc["samples"]
    t = np.array([s["t"] for s in samples])
    # every dt from 0, plus one at exactly the duration
    assert t[0] == 0.0 and t[-1] == T
    np.testing.assert_allclose(np.diff(t[:-1]), 0.1, atol=1e-9)
    assert 0 < T - t[-2] <= 0.1 + 1e-9
    limits = doc["limits"]
    assert limits["max_acceleration"] == 1.0 and limits["max_jerk"] == 0.3 and limits["max_snap"] == 0.5
    nu = limits["max_speed_per_segment"]
    assert len(nu) == 3 and all(0 < v <= 2.0 for v in nu)
    seg = np.array([s["segment"] for s in samples])
    assert seg[0] == 1 and seg[-1] == 3 and np.all(np.diff(seg) >= 0)
    v = np.array([s["velocity"] for s in samples])
    a = np.array([s["acceleration"] for s in samples])
    j = np.array([s["jerk"] for s in samples])
    speed = np.linalg.norm(v, axis=1)
    assert np.all(speed <= np.array(nu)[seg - 1] + 1e-6)
    assert np.linalg.norm(a, axis=1).max() <= 1.0 + 1e-6 and np.linalg.norm(j, axis=1).max() <= 0.3 + 1e-6
    p = np.array([s["position"] for s in samples])
    plan = yaml.safe_load((ROOT / "config/plans/example1.yaml").read_text())
    np.testing.assert_allclose(p[0], plan["waypoints"][0]["position"], atol=1e-9)
    np.testing.assert_allclose(p[-1], plan["waypoints"][-1]["position"], atol=1e-9)
    np.testing.assert_allclose(speed[[0, -1]], 0.0, atol=1e-9)
    # the samples are the derivatives of each other (finite differences of position match velocity)
    np.testing.assert_allclose(np.gradient(p[:-1], t[:-1], axis=0)[5:-5], v[:-1][5:-5], atol=0.02)


@pytest.mark.parametrize("args, code, needle", [
    (["config/plans/example1.yaml", "--backend", "bspline", "--dt", "-1"], 2, "--dt"),
    (["config/plans/example1.yaml", "--backend", "bspline", "--wind", "1,2"], 2, "--wind"),
    (["config/plans/example1.yaml", "--backend", "warp"], 2, "invalid choice"),
    (["nope.yaml", "--backend", "bspline"], 1, "no such file"),
])
def test_bad_arguments(args, code, needle):
    result = plan_trajectory(*args)
    assert result.returncode == code
    assert needle in result.stderr


def test_invalid_plan_exits_1(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text((ROOT / "config/plans/example1.yaml").read_text().replace("speed: 2", "speed: -2", 1))
    result = plan_trajectory(str(bad), "--backend", "bspline")
    assert result.returncode == 1 and "segment.speed" in result.stderr

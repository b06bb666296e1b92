"""Two seeded chaos flights (scripts/chaos flights N runs many): `cinecopter fly example1` while a node is SIGKILLed
mid-flight and restarted, and a second client submits plans and sends goals; the properties are checked from the
bag by scripts/chaos_bag.py (corridor within 0.5 m, never below 0.5 m, hover failsafe within 0.5 s of losing the
references, a clear mission result, the restarted node rejoins).
"""
from __future__ import annotations

import sys

import numpy as np
import pytest

from conftest import ROOT

sys.path.insert(0, str(ROOT / "scripts"))
from chaos_flights import fly_one  # noqa: E402

from cinecopter_ros.mission.summary import read_flight  # noqa: E402

pytestmark = pytest.mark.graph  # node processes over DDS


def fault_applied(r, flight_dir) -> str:
    """The assertion message when the fault was not applied: the flight's own result and the end of fly's stderr
    (a flight that ended before its fault instant is a failure of the flight, not of the harness)."""
    tail = (flight_dir / "fly.stderr").read_text(errors="replace").strip().splitlines()[-15:]
    return f"{r.kill}; fly exit {r.exit_code}: {r.message!r}; stderr:\n" + "\n".join(tail)


def late_after(bag, t: float, within: float = 1.0) -> int:
    """Late periods the paced simulator counted (its /diagnostics) in the ``within`` s of sim time after ``t``."""
    late = read_flight(bag)["late_periods"]
    stamps = late[:, 0] * 1e-9
    return int(late[stamps <= t + within, 1].max(initial=0) - late[stamps <= t, 1].max(initial=0))


@pytest.mark.timeout(600)
def test_chaos_flight_executor_killed_hovers_and_ends_with_a_clear_result(tmp_path):
    r = fly_one(7, tmp_path, real_time_factor=2.0, node="mission_executor", plan="example1")
    assert r.kill.restarted, fault_applied(r, tmp_path / f"flight-{r.seed:04d}")
    assert not r.violations, r.violations
    assert r.exit_code == 4 and "mission_executor" in r.message, (r.exit_code, r.message)
    # the simulator times its failsafe itself (/diagnostics failsafe_since): 0.5 s and at most one autopilot step
    assert r.figures["reference_losses"] >= 1 and 0.5 - 1e-6 <= r.figures["hover_after_s"] <= 0.511, r.figures
    assert r.figures["corridor_excess_m"] <= 0.5 and r.figures["min_altitude_m"] >= 0.5, r.figures
    assert r.figures["rejoined"] is True  # the restarted executor serves /mission/execute again
    assert sum(r.second_client.values()) > 0
    # the paced simulator counted the periods the dead executor's setpoints missed (0.5 s of sim time until the
    # stream is no longer live: about 50 for it, as many for each camera topic that answers it)
    assert late_after(tmp_path / "flight-0007" / "flight.mcap", r.kill.killed_sim_s) >= 40


@pytest.mark.timeout(600)
@pytest.mark.realtime  # flown at real time: run beside the others
def test_chaos_flight_camera_killed_rejoins_without_a_jump(tmp_path):
    # at real time: at twice real time a slow machine starved the executor during the restart's start-up (then the
    # hover failsafe's straight-ahead braking left a corner's corridor by 1.15 m, fixed since), which is not what
    # this test is about
    r = fly_one(11, tmp_path, real_time_factor=1.0, node="camera_controller", plan="example1")
    assert r.kill.restarted, fault_applied(r, tmp_path / f"flight-{r.seed:04d}")
    assert not r.violations, r.violations
    # flown, or (a loaded machine: the restart's start-up starves the executor of CPU and the paced simulator's
    # hover failsafe latches) abandoned with the autopilot's reason, never a success the drone did not fly
    assert r.exit_code == 0 or (r.exit_code == 4 and "autopilot hovers on its failsafe" in r.message), r.message
    assert r.figures["corridor_excess_m"] <= 0.5 and r.figures["min_altitude_m"] >= 0.5, r.figures
    if r.figures["rejoined"] is not None:  # None: the flight ended while the node was still starting
        # what a viewer sees: the filmed camera around the rejoin (a violation above 20 deg/s, asserted above too)
        assert r.figures["camera_rate_at_rejoin_deg_s"] <= 20.0, r.figures
        # the restart's first reference starts from the /camera/pose the controller read, up to a pose period and
        # its latency old, while the gimbal (its references silent) turns the camera with the heading at up to
        # 18 deg/s: 1.10 deg in a fresh-clone run; the gimbal rejoins it at a bounded rate, so no jump is flown
        assert r.figures["camera_jump_deg"] < 3.0, r.figures
    assert late_after(tmp_path / "flight-0011" / "flight.mcap", r.kill.killed_sim_s) >= 40  # both camera topics


@pytest.mark.timeout(600)
@pytest.mark.parametrize("rtf", [pytest.param(1.0, marks=pytest.mark.realtime), 0.0],  # real time: run beside
                         ids=["real-time", "lockstep"])
def test_chaos_flight_camera_frozen_resumes_without_a_whip(tmp_path, rtf):
    """The camera controller stopped (SIGSTOP) for 1.8 s and let go on: its queues full of old setpoints, it
    catches up in trajectory time, far from where the gimbal held; the autopilot rejoins its references at a
    bounded rate. In lockstep the simulator stops waiting for it after 1 s of wall time: a 1.5 s stall there flew a
    133 deg/s jump of the filmed camera before (a CI run's 138 deg/s in the windy ANAFI flight)."""
    # In lockstep the graph flies the rest of a short plan in the second the simulator stops waiting: example 1's
    # 18 s ended before the controller resumed once the freeze came late (this process, which triggers it, lagging
    # 2-3 s of graph time behind a fast graph); benchmark2's 47 s leave the resumption in the flight.
    plan = "example1" if rtf > 0 else "benchmark2"
    r = fly_one(11, tmp_path, real_time_factor=rtf, node="camera_controller", plan=plan, fault="freeze")
    assert r.kill.fault == "freeze" and r.kill.restarted, fault_applied(r, tmp_path / "flight-0011")
    assert not r.violations, r.violations
    # the executor's stream never stops for the frozen node: Fast DDS's default 1 s health check of the frozen
    # reader's shared-memory port stopped it for 1.0 s in about one run in eight (now UDP only: config/fastdds.xml)
    stamps = np.array(sorted(read_flight(tmp_path / "flight-0011" / "flight.mcap")["setpoints"])) * 1e-9
    gap = np.diff(stamps).max()
    assert gap < 0.3, f"the setpoints stopped for {gap:.2f} s"
    assert r.exit_code == 0, r.message
    assert r.figures["rejoined"] is True
    print(f"camera frozen {r.kill.delay_s:.2f} s: flown camera rate around the resumption "
          f"{r.figures['camera_rate_at_rejoin_deg_s']:.2f} deg/s")
    assert r.figures["camera_rate_at_rejoin_deg_s"] <= 20.0

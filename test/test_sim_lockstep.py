"""sim/lockstep.py: the clock waits for every live reference topic's previous period, and drops a silent one."""
import threading

import pytest
import time

from cinecopter_ros.sim.lockstep import Lockstep


def test_wait_returns_once_every_live_topic_delivered_the_previous_period():
    ls = Lockstep(window=0.5, max_wait=2.0, period=0.01)
    for topic in ("a", "b"):
        ls.delivered(topic, 0.99)  # both live, both at the previous period of t = 1.00
    assert ls.wait(1.00) == []
    assert sorted(ls.live(1.01)) == ["a", "b"]
    done = []
    waiter = threading.Thread(target=lambda: done.append(ls.wait(1.01)))
    t0 = time.monotonic()
    waiter.start()
    time.sleep(0.05)
    ls.delivered("a", 1.00)
    time.sleep(0.05)
    assert not done  # "b" still missing: no wake-up that returns
    ls.delivered("b", 1.00)
    waiter.join(1.0)
    assert done == [[]] and time.monotonic() - t0 < 1.0


def test_a_silent_topic_is_dropped_after_max_wait_and_rejoins_with_its_next_message():
    ls = Lockstep(window=0.5, max_wait=0.2, period=0.01)
    ls.delivered("a", 0.99)
    ls.delivered("b", 0.99)
    ls.delivered("a", 1.00)
    t0 = time.monotonic()
    assert ls.wait(1.01) == ["b"]
    assert 0.15 < time.monotonic() - t0 < 1.0
    assert ls.live(1.01) == ["a"]
    ls.delivered("b", 1.01)
    assert sorted(ls.live(1.02)) == ["a", "b"]


def test_release_ends_the_wait_under_way_and_every_later_one():
    """At shutdown (`fly` stops the other nodes first) the simulator's loop waited up to max_wait for references
    that would never come: 0.5-0.9 s of every flight's teardown. release() ends that wait, and no later one blocks."""
    ls = Lockstep(window=0.5, max_wait=30.0, period=0.01)
    ls.delivered("a", 0.99)
    done = []
    waiter = threading.Thread(target=lambda: done.append(ls.wait(1.01)))
    waiter.start()
    time.sleep(0.05)
    assert not done  # "a" has not delivered 1.00: blocked
    ls.release()
    waiter.join(5.0)
    assert done == [[]]  # released, not dropped after 30 s
    assert ls.wait(1.02) == [] and ls.live(1.02) == ["a"]


def test_depth_two_lets_one_more_period_be_in_flight():
    ls = Lockstep(window=0.5, max_wait=0.2, period=0.01, depth=2)
    ls.delivered("a", 0.99)
    assert ls.wait(1.01) == []  # 0.99 >= 1.01 - 2 periods


def test_a_node_that_dies_between_its_two_topics_costs_one_wait_not_two():
    ls = Lockstep(window=0.5, max_wait=0.3, period=0.01)
    for topic in ("camera", "heading"):
        ls.delivered(topic, 0.99)
    ls.delivered("camera", 1.00)  # then the node dies before its heading of 1.00
    t0 = time.monotonic()
    assert ls.wait(1.01) == ["heading"]
    assert ls.wait(1.02) == ["camera"]  # silent as long already: dropped at once
    assert 0.25 < time.monotonic() - t0 < 0.45
    assert ls.live(1.02) == []


def test_behind_names_the_live_topics_whose_previous_period_is_missing_without_waiting():
    ls = Lockstep(window=0.5, max_wait=5.0, period=0.01)
    ls.delivered("a", 0.99)
    ls.delivered("b", 0.98)  # one period late for t = 1.00
    ls.delivered("c", 0.40)  # silent for longer than the window: not live, not late
    t0 = time.monotonic()
    assert ls.behind(1.00) == ["b"]
    assert time.monotonic() - t0 < 0.1  # a paced simulator counts, it does not wait
    ls.delivered("b", 0.99)
    assert ls.behind(1.00) == []


class _Wall:
    """A wall clock the test moves: sleep advances it (the schedule's arithmetic, no real waiting)."""

    def __init__(self):
        self.t, self.sleeps = 100.0, []

    def __call__(self):
        return self.t

    def sleep(self, s):
        self.sleeps.append(s)
        self.t += s


def test_paced_steps_follow_the_wall_schedule_and_count_late_periods():
    from cinecopter_ros.sim.pacing import Pacing

    wall, ls = _Wall(), Lockstep(window=0.5, max_wait=1.0, period=0.01)
    pacing = Pacing(2.0, 1.0, 0.01, ls, wall=wall, sleep=wall.sleep)
    ls.delivered("/mission/flat_setpoint", 0.99)
    assert pacing.before_step(1.00) == [] and wall.sleeps[-1] == pytest.approx(0.005)  # 10 ms of sim at 2x
    assert pacing.late_periods == {}
    assert pacing.before_step(1.01) == [] and wall.sleeps[-1] == pytest.approx(0.005)
    assert pacing.late_periods == {"/mission/flat_setpoint": 1}  # its 1.00 message never came: late, not waited for
    wall.t += 1.0  # the machine stalled: the steps after it run at once until the schedule is met (no period skipped)
    n = len(wall.sleeps)
    pacing.before_step(1.02)
    assert len(wall.sleeps) == n


def test_lockstep_waits_while_a_reference_stream_is_live_and_paces_at_the_idle_factor_otherwise():
    from cinecopter_ros.sim.pacing import Pacing

    wall, ls = _Wall(), Lockstep(window=0.5, max_wait=1.0, period=0.01)
    pacing = Pacing(0.0, 1.0, 0.01, ls, wall=wall, sleep=wall.sleep)
    assert pacing.before_step(1.00) == [] and wall.sleeps == [pytest.approx(0.01)]  # idle: hovering at real time
    ls.delivered("/mission/flat_setpoint", 1.00)
    ls.delivered("/mission/flat_setpoint", 1.01)
    assert pacing.before_step(1.02) == [] and len(wall.sleeps) == 1  # in lockstep: no sleep, the stream is there
    assert pacing.late_periods == {}

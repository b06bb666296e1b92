"""Mission executor core (no rclpy): which reference is flown at each instant of a mission.

Phases: ``approach`` (rest-to-rest to waypoint 0 when the drone hovers more than 0.5 m away, docs/ros-interfaces.md),
``preroll`` (hover at waypoint 0 while the camera turns to the shot's start, mission/preroll.py), ``flight`` (the
planned trajectory, trajectory time 0 .. duration), ``braking`` (after a cancel: a smooth stop from the
reference state being flown), then ``hold`` at the last reference, at rest. Times are the graph's (simulation) time.

Online planning (interfaces.md §2.1): the trajectory may arrive window by window. :meth:`MissionExecutor.amend`
takes each newer publication of the plan flown (its committed pieces are the ones flown, so the switch is seamless)
and each splice of a live amendment, flown from its splice time on. A drone that reaches the end of what is committed
flies the provisional tail (counted in ``provisional_tails``), which ends at rest inside the corridor; if nothing
newer came by its end, the mission ends there, short of the plan.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cinecopter_ros.flightplan.prepared import Limits
from cinecopter_ros.mission.motions import approach_trajectory, brake_trajectory
from cinecopter_ros.mission.updates import TrajectoryUpdate
from cinecopter_ros.mission.preroll import PreRoll
from cinecopter_ros.planning.trajectory import Trajectory

APPROACH_DISTANCE = 0.5  # m (docs/ros-interfaces.md)


@dataclass
class FlatReference:
    """One instant of the flat output: position and derivatives 1..4 (ENU, SI), heading (rad) and its rate."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray
    snap: np.ndarray
    heading: float
    heading_rate: float
    trajectory_time: float
    phase: str


class HeadingProfile:
    """The plan's camera yaw reference along the trajectory (before smoothing), sampled and unwrapped.

    Without a camera model (``yaw`` None) the heading follows the horizontal velocity and keeps its last defined
    value at rest (thesis (5.5)).
    """

    def __init__(self, trajectory: Trajectory, yaw: np.ndarray | None = None, dt: float = 0.01,
                 initial: float = 0.0):
        self.t = trajectory.sample_times(dt)
        if yaw is None:
            v = trajectory.evaluate(self.t + trajectory.pieces[0].t0, 1)
            yaw = np.arctan2(v[:, 1], v[:, 0])
            moving = np.hypot(v[:, 0], v[:, 1]) > 1e-3
            last = initial
            for i in range(len(yaw)):
                if moving[i]:
                    last = yaw[i]
                yaw[i] = last
        self.yaw = np.unwrap(np.asarray(yaw, dtype=float))
        self.rate = np.gradient(self.yaw, self.t) if len(self.t) > 1 else np.zeros_like(self.yaw)

    def at(self, t: float) -> tuple[float, float]:
        return float(np.interp(t, self.t, self.yaw)), float(np.interp(t, self.t, self.rate))


@dataclass(frozen=True)
class FlightInputs:
    """What a mission flies for one publication of a plan: the update, the whole trajectory of the flight (the
    update's own, or joined to the ones it splices, :class:`cinecopter_ros.mission.latch.FlightLatch`) and the
    camera yaw reference along it."""

    update: TrajectoryUpdate
    trajectory: Trajectory
    heading: HeadingProfile

    @classmethod
    def whole(cls, plan_id: str, trajectory: Trajectory, heading: HeadingProfile | None = None) -> "FlightInputs":
        """A trajectory planned whole (complete, every piece committed)."""
        update = TrajectoryUpdate(plan_id, trajectory, len(trajectory.pieces), True)
        return cls(update, trajectory, heading or HeadingProfile(trajectory))


class MissionExecutor:
    def __init__(self, inputs: FlightInputs, limits: Limits, approach_speed: float = 1.0):
        self._fly(inputs)
        self.limits = limits
        self.approach_speed = approach_speed
        self.phase = "idle"
        self.motion: Trajectory | None = None
        self.motion_start = 0.0
        self.flight_start: float | None = None
        self.hold_reference: FlatReference | None = None
        self.cancelled = False
        self.t0 = self.trajectory.pieces[0].t0
        self.pending: dict[str, FlightInputs] = {}  # plan id replaced -> the splice that replaces it
        self.provisional_tails = 0
        self.on_tail = False
        self.stopped_short = False
        self.abandoned = ""  # why the mission was abandoned (mission/autopilot_watch.py), "" if it was not
        self.last_progress = 0.0
        self.last_reference_at = -np.inf  # graph time of the last call of reference()

    def _fly(self, inputs: FlightInputs) -> None:
        self.update, self.trajectory, self.heading = inputs.update, inputs.trajectory, inputs.heading
        self.plan_id = inputs.update.plan_id
        self.on_tail = False

    @property
    def succeeded(self) -> bool:
        return self.finished and not self.cancelled and not self.stopped_short and not self.abandoned

    def abandon(self, reason: str, drone_position, drone_heading: float, flown_until: float) -> None:
        """End the mission where the drone is (the autopilot follows none of its references): held at rest at
        ``drone_position``, from where the autopilot's failsafe takes a stream again. The hold's trajectory time is
        the one of the last reference the autopilot flew, graph time ``flown_until``: where on the plan the drone
        is, not where the references had gone (a chaos flight's check judged the hover 6 m outside a later leg)."""
        zero = np.zeros(3)
        if self.flight_start is not None:
            ttime = float(np.clip(flown_until - self.flight_start, 0.0, self.update.end - self.t0))
        else:
            ttime = 0.0  # before the flight (approach, pre-roll): at the start
        self.hold_reference = FlatReference(np.asarray(drone_position, float), zero, zero, zero, zero,
                                            float(drone_heading), 0.0, ttime, "hold")
        self.phase, self.abandoned = "hold", str(reason)

    def start(self, now: float, drone_position, drone_heading: float = 0.0, preroll: float = 0.0,
              wait_for_camera: bool = False) -> None:
        """``preroll``: seconds the camera needs before the trajectory starts (mission/preroll.py); the approach
        leg counts towards it (the camera turns during the approach too). ``wait_for_camera``: the trajectory also
        waits for the camera controller's first reference of the mission (``preroll.camera_ready``)."""
        start = self.trajectory.evaluate(self.t0)
        distance = float(np.linalg.norm(np.asarray(drone_position, float) - start))
        self.preroll = PreRoll(now, preroll)
        self.preroll.camera_ready = not wait_for_camera
        self.preroll.reference_still |= not wait_for_camera  # nobody to hear from: the time and the camera decide
        # the heading flown while the camera turns: the drone's own, as on the approach (the autopilot falls back on
        # it until the camera controller's heading arrives: the plan's start heading would whip the drone there)
        self.preroll_heading = drone_heading
        if distance > APPROACH_DISTANCE:
            self.phase, self.motion, self.motion_start = "approach", approach_trajectory(
                drone_position, start, self.limits, self.approach_speed), now
            self.approach_heading = drone_heading
        else:
            self._after_approach(now)

    def _after_approach(self, now: float) -> None:
        if self.preroll.done(now):
            self.phase, self.flight_start = "flight", now
        else:
            self.phase = "preroll"

    def trajectory_time(self, now: float) -> float | None:
        """Trajectory time flown at ``now`` (None outside the flight phase)."""
        if self.phase != "flight" or self.flight_start is None:
            return None
        return now - self.flight_start

    def amend(self, inputs: FlightInputs, now: float) -> str | None:
        """Take a newer publication: of the plan flown (streaming), or a splice of it (a live amendment, flown from
        its splice time). None when taken, else why not (the flight goes on unchanged)."""
        update = inputs.update
        if self.cancelled or self.finished:
            return "the mission is ending"
        ttime = self.trajectory_time(now)
        if update.plan_id == self.plan_id:
            if not update.extends(self.update):
                return f"plan {update.plan_id}: not a continuation of the trajectory flown"
            if self.on_tail:
                return (f"plan {update.plan_id}: arrived after the drone left the committed part "
                        f"(t = {ttime:.2f} s): it flies the provisional tail")
            self._fly(inputs)
            return None
        chain = {self.plan_id, *(p.update.plan_id for p in self.pending.values())}
        if update.splice_from not in chain:
            return f"plan {update.plan_id}: splices {update.splice_from or 'nothing'}, not the flight of {self.plan_id}"
        if update.splice_from == self.plan_id and ttime is not None and self.t0 + ttime > update.splice_time:
            return (f"plan {update.plan_id}: splice at t = {update.splice_time:.2f} s arrived at t = {ttime:.2f} s, "
                    f"too late")
        self.pending[update.splice_from] = inputs
        return None

    def _switch(self, t: float) -> None:
        """Fly the splices whose time has come (a chain of amendments in one tick, last one winning)."""
        while self.plan_id in self.pending and t >= self.pending[self.plan_id].update.splice_time - 1e-9:
            self._fly(self.pending.pop(self.plan_id))

    def cancel(self, now: float) -> None:
        """Brake to hover on a smooth stop from the reference being flown."""
        if self.phase in ("hold", "braking", "idle"):
            self.cancelled = True
            return
        if self.phase == "preroll":  # at rest at waypoint 0: stop there
            self.hold_reference = self._at_start("hold")
            self.phase, self.cancelled = "hold", True
            return
        ref = self.reference(now)
        state = np.array([ref.position, ref.velocity, ref.acceleration, ref.jerk])
        self.brake_heading = ref.heading
        self.motion, self.motion_start, self.phase = brake_trajectory(state, self.limits, self.approach_speed), now, "braking"
        self.cancelled = True

    def _from(self, traj: Trajectory, t: float, heading: tuple[float, float], phase: str, ttime: float) -> FlatReference:
        values = traj.derivatives(t, 5)
        return FlatReference(*values, heading=heading[0], heading_rate=heading[1], trajectory_time=ttime, phase=phase)

    def _at_start(self, phase: str) -> FlatReference:
        """At rest at the trajectory's start (waypoint 0), trajectory time 0, the drone's heading held."""
        zero = np.zeros(3)
        return FlatReference(self.trajectory.evaluate(self.t0), zero, zero, zero, zero, self.preroll_heading, 0.0,
                             0.0, phase)

    def reference(self, now: float) -> FlatReference | None:
        """The reference to fly at ``now`` (None before start); advances the phases."""
        previous, self.last_reference_at = self.last_reference_at, now
        if self.phase == "idle":
            return None
        if self.phase in ("approach", "braking"):
            local = now - self.motion_start
            if local < self.motion.duration:
                held = self.approach_heading if self.phase == "approach" else self.brake_heading
                ttime = 0.0 if self.phase == "approach" else self.hold_time()
                return self._from(self.motion, self.motion.pieces[0].t0 + local, (held, 0.0), self.phase, ttime)
            if self.phase == "approach":
                self._after_approach(self.motion_start + self.motion.duration)
            else:
                end = self._from(self.motion, self.motion.pieces[0].t1, (self.brake_heading, 0.0), "hold", self.hold_time())
                self.phase, self.hold_reference = "hold", end
        if self.phase == "preroll":
            if not self.preroll.done(now):
                return self._at_start("preroll")
            # on time (the last reference came before the pre-roll's end): from that end, so the first one flown is
            # at most one period in; held longer for the camera: from now (trajectory time 0). From the end whenever
            # the camera let go within 20 ms of it skipped two periods: jerk stepped by 2 s_max dt
            end = self.preroll.end
            self.phase, self.flight_start = "flight", end if previous < end else now
        if self.phase == "flight":
            ttime = now - self.flight_start
            t = self.t0 + ttime
            self._switch(t)
            if not self.on_tail and not self.update.complete and t > self.update.committed_end + 1e-9:
                self.on_tail = True  # the planner is behind: the provisional tail stops the drone in the corridor
                self.provisional_tails += 1
            end = self.update.end
            if t < end:
                return self._from(self.trajectory, t, self.heading.at(ttime), "flight", ttime)
            ttime = end - self.t0
            self.stopped_short = not self.update.complete
            self.phase = "hold"
            self.hold_reference = self._from(self.trajectory, end, (self.heading.at(ttime)[0], 0.0), "hold", ttime)
        ref = self.hold_reference
        zero = np.zeros(3)
        return FlatReference(ref.position, zero, zero, zero, zero, ref.heading, 0.0, ref.trajectory_time, "hold")

    def awaits_planner(self, now: float) -> bool:
        """True when the reference at ``now`` would leave the committed part of a plan still being planned (no
        splice taking over by then): flown, it would commit the drone to the provisional tail. A simulation in
        lockstep waits for the planner there instead, as a drone flying in real time would not outrun it."""
        if self.phase != "flight" or self.flight_start is None or self.on_tail or self.cancelled \
                or self.update.complete:
            return False
        t = self.t0 + now - self.flight_start
        splice = self.pending.get(self.plan_id)
        if splice is not None and t >= splice.update.splice_time - 1e-9:
            return False
        return t > self.update.committed_end + 1e-9

    def hold_time(self) -> float:
        if self.flight_start is None:
            return 0.0
        return float(np.clip(self.motion_start - self.flight_start, 0.0, self.update.end - self.t0))

    @property
    def finished(self) -> bool:
        return self.phase == "hold"

    def progress(self, now: float) -> float:
        """Trajectory time over the duration planned so far (never decreasing); 1 only at a completed plan."""
        if self.flight_start is None or self.phase in ("idle", "approach", "preroll"):
            return 0.0
        if self.succeeded:
            return 1.0
        t = min(now, self.motion_start) if self.cancelled else now
        value = float(np.clip((t - self.flight_start) / (self.update.end - self.t0), 0.0, 1.0))
        if self.cancelled or self.stopped_short or not self.update.complete:
            value = min(value, 1.0 - 1e-6)
        self.last_progress = max(self.last_progress, value)
        return self.last_progress

    def next_waypoint(self, trajectory_time: float) -> int:
        """0-based index of the next waypoint to validate: leg i leads to waypoint i."""
        if self.t0 + trajectory_time >= self.update.end:
            return int(self.trajectory.pieces[-1].segment)
        return int(self.trajectory.segment_at(self.t0 + trajectory_time))

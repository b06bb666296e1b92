"""One pass over a recorded flight's bag into plain arrays (what the view and the report show).

Times are seconds since the bag's first message (`FlightData.start_ns`); in a simulated flight the simulator's clock
starts at 0, so they are simulation time. Stamped messages use their header stamp, the others their log time.
A bag that cannot be read (truncated, corrupt, not MCAP) or that lacks a topic the flight needs is a
FlightBagError whose message names the file and what is wrong.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

try:
    from zstandard import ZstdError as _ZstdError
except ImportError:  # mcap reads uncompressed and lz4 chunks without it
    class _ZstdError(Exception):
        pass

from cinecopter_ros.bag.errors import BagError
from cinecopter_ros.bag.info import read_info
from cinecopter_ros.ros.stamps import stamp_nanoseconds
from cinecopter_ros.viz.scene import subject_name

# Without these there is no flight to look at: the plan, its trajectory, the reference flown and the drone's state.
REQUIRED_TOPICS = ("/flight_plan/active", "/trajectory/active", "/mission/flat_setpoint", "/drone/odom")
OPTIONAL_TOPICS = ("/drone/ground_truth", "/trajectory/path", "/trajectory/status", "/camera/pose", "/camera/zoom", "/camera/reference",
                   "/camera/heading_reference", "/gimbal/joint_states", "/gimbal/command", "/diagnostics", "/rosout")


class FlightBagError(ValueError):
    """The bag cannot be shown or reported: unreadable, or without a topic a flight needs (named)."""


@dataclass
class Leg:
    """Leg i of the plan (from waypoint i-1 to waypoint i), as the flight-plan server prepared it."""
    index: int                 # 1-based, as TrajectoryPiece.segment
    start: np.ndarray          # w_{i-1} (m, ENU)
    end: np.ndarray            # w_i
    speed: float               # v_i as submitted (m/s)
    prepared_speed: float      # ν_i (thesis (3.5), (5.11))
    corridor_radius: float     # r_corr,i (m; 0 on a hold leg)
    is_hold: bool
    camera: dict               # axis -> {"kind", "value", "offset", "point"(3,)}


@dataclass
class Waypoint:
    position: np.ndarray
    type: str
    prepared_type: str
    radius: float
    prepared_radius: float     # validation radius after preprocessing (m; sphere only)


@dataclass
class TimeSeries:
    """Samples of one topic: t (s since the bag start) and named columns (arrays of len(t) rows)."""
    t: np.ndarray
    columns: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.t.size)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]


@dataclass
class FlightData:
    path: Path
    start_ns: int
    duration_s: float
    topic_counts: dict
    plan_id: str
    plan_name: str
    drone: str
    limits: dict                       # max_acceleration, max_jerk, max_snap of the plan
    waypoints: list
    legs: list
    trajectory: object                 # the decoded cinecopter_msgs/Trajectory
    trajectory_log_t: float            # when it was latched (s)
    planned_path: np.ndarray           # (n, 3) from /trajectory/path, else sampled from the exact pieces
    setpoints: TimeSeries              # /mission/flat_setpoint: pos, vel, acc, jerk, snap (n,3), traj_time, heading
    odom: TimeSeries                   # /drone/odom, the autopilot's estimate: pos, quat (x,y,z,w), vel (world)
    ground_truth: TimeSeries           # /drone/ground_truth, the true state: same columns (empty in older bags)
    camera_pose: TimeSeries            # /camera/pose: pos, quat
    camera_zoom: TimeSeries            # /camera/zoom: zoom
    camera_reference: TimeSeries       # /camera/reference: quat, zoom
    heading_reference: TimeSeries      # /camera/heading_reference: heading
    gimbal: TimeSeries                 # /gimbal/joint_states: angles (n,3) yaw, pitch, roll
    gimbal_command: TimeSeries
    diagnostics: list                  # dicts: t, level, name, message, values {key: str}
    log: list                          # /rosout: dicts t, level, name, msg
    planning_status: list              # dicts: t, plan_id, state, message
    missing_optional: list             # optional topics absent from the bag
    subjects: dict = field(default_factory=dict)  # NAME -> TimeSeries pos of /targets/NAME/pose (stamp time)

    @property
    def flown(self) -> TimeSeries:
        """What the drone really did: the ground truth, or the odometry of a bag recorded without one."""
        return self.ground_truth if len(self.ground_truth) else self.odom


def _vec(v) -> tuple:
    return (v.x, v.y, v.z)


def _series(rows: list, names: tuple, start_ns: int) -> TimeSeries:
    """rows: (stamp_ns, col0, col1, ...) -> TimeSeries sorted by time (stable: equal stamps keep bag order)."""
    if not rows:
        return TimeSeries(np.zeros(0), {n: np.zeros((0,)) for n in names})
    t = np.array([r[0] for r in rows], dtype=np.int64)
    order = np.argsort(t, kind="stable")
    cols = {n: np.asarray([rows[i][k + 1] for i in order], dtype=float) for k, n in enumerate(names)}
    return TimeSeries((t[order] - start_ns) * 1e-9, cols)


def _camera(b) -> dict:
    return {"kind": b.kind, "value": float(b.value), "offset": float(b.offset), "rate": float(b.rate),
            "point": np.array(_vec(b.point), dtype=float), "target": str(getattr(b, "target", "") or "")}


def _read_plan(msg):
    waypoints = [Waypoint(np.array(_vec(w.position), dtype=float), w.type, w.prepared_type, float(w.radius),
                          float(w.prepared_radius)) for w in msg.waypoints]
    legs = []
    for i, s in enumerate(msg.segments, start=1):
        if i >= len(waypoints):
            raise FlightBagError(f"/flight_plan/active: {len(msg.segments)} segments for {len(waypoints)} waypoints")
        legs.append(Leg(i, waypoints[i - 1].position, waypoints[i].position, float(s.speed), float(s.prepared_speed),
                        float(s.corridor_radius), bool(s.is_hold),
                        {axis: _camera(getattr(s, axis)) for axis in ("yaw", "pitch", "roll", "zoom")}))
    limits = {"max_acceleration": float(msg.max_acceleration), "max_jerk": float(msg.max_jerk),
              "max_snap": float(msg.max_snap)}
    return waypoints, legs, limits


def _world_velocity(quat_xyzw: np.ndarray, v_body: np.ndarray) -> np.ndarray:
    """nav_msgs/Odometry twist is in the child frame (base_link, FLU): rotate it into map."""
    from scipy.spatial.transform import Rotation
    if quat_xyzw.shape[0] == 0:
        return v_body.reshape(-1, 3)
    return Rotation.from_quat(quat_xyzw).apply(v_body)


def _topic_counts(path: Path):
    """(bag info, messages per topic); FlightBagError for an unreadable bag or one without a flight's topics."""
    try:
        info = read_info(path)
    except BagError as exc:
        raise FlightBagError(str(exc)) from None
    counts: dict = {}
    for t in info.topics:
        counts[t.name] = counts.get(t.name, 0) + t.count
    missing = [t for t in REQUIRED_TOPICS if counts.get(t, 0) == 0]
    if missing:
        raise FlightBagError(f"{path}: no messages on {', '.join(missing)}: a recorded flight needs "
                             f"{', '.join(REQUIRED_TOPICS)} (was it recorded by 'cinecopter fly'?)")
    return info, counts


def _gimbal_row(msg, log_time: int) -> tuple:
    by_name = dict(zip(msg.name, msg.position))
    return (stamp_nanoseconds(msg.header.stamp) or log_time,
            tuple(by_name.get(f"gimbal_{a}", np.nan) for a in ("yaw", "pitch", "roll")))


class _Rows:
    """What one pass over the bag collects: rows per stream, event lists, the latched messages (last one kept)."""

    def __init__(self, start_ns: int):
        self.start = start_ns
        self.streams = {name: [] for name in ("sp", "od", "gt", "cp", "cz", "cr", "hr", "gj", "gc")}
        self.subjects: dict[str, list] = {}
        self.diagnostics, self.log, self.status = [], [], []
        self.plan = self.trajectory = self.path = None
        self.trajectory_log = 0

    def _t(self, log_time: int) -> float:
        return (log_time - self.start) * 1e-9

    def add(self, topic: str, message, msg) -> None:
        s = self.streams
        if topic == "/mission/flat_setpoint":
            s["sp"].append((stamp_nanoseconds(msg.header.stamp), _vec(msg.position), _vec(msg.velocity),
                            _vec(msg.acceleration), _vec(msg.jerk), _vec(msg.snap), msg.trajectory_time, msg.heading))
        elif topic in ("/drone/odom", "/drone/ground_truth"):
            p, q, v = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist.linear
            s["od" if topic == "/drone/odom" else "gt"].append(
                (stamp_nanoseconds(msg.header.stamp), _vec(p), (q.x, q.y, q.z, q.w), _vec(v)))
        elif topic == "/camera/pose":
            p, q = msg.pose.position, msg.pose.orientation
            s["cp"].append((stamp_nanoseconds(msg.header.stamp), _vec(p), (q.x, q.y, q.z, q.w)))
        elif topic == "/camera/zoom":
            s["cz"].append((message.log_time, msg.data))
        elif topic == "/camera/reference":
            q = msg.orientation
            s["cr"].append((stamp_nanoseconds(msg.header.stamp), (q.x, q.y, q.z, q.w), msg.zoom))
        elif topic == "/camera/heading_reference":
            s["hr"].append((stamp_nanoseconds(msg.header.stamp), msg.heading))
        elif topic in ("/gimbal/joint_states", "/gimbal/command"):
            s["gj" if topic == "/gimbal/joint_states" else "gc"].append(_gimbal_row(msg, message.log_time))
        elif topic == "/diagnostics":
            self.diagnostics += [{"t": self._t(message.log_time), "level": int(st.level), "name": st.name,
                                  "message": st.message, "values": {kv.key: kv.value for kv in st.values}}
                                 for st in msg.status]
        elif topic == "/rosout":
            self.log.append({"t": self._t(message.log_time), "level": int(msg.level), "name": msg.name,
                             "msg": msg.msg})
        elif topic == "/trajectory/status":
            self.status.append({"t": self._t(message.log_time), "plan_id": msg.plan_id, "state": msg.state,
                                "message": msg.message})
        elif topic == "/flight_plan/active":
            self.plan = msg
        elif subject_name(topic):
            p = msg.pose.position
            self.subjects.setdefault(subject_name(topic), []).append(
                (stamp_nanoseconds(msg.header.stamp) or message.log_time, _vec(p)))
        elif topic == "/trajectory/active":
            self.trajectory, self.trajectory_log = msg, message.log_time
        elif topic == "/trajectory/path":
            self.path = msg


def _read_rows(path: Path, start_ns: int, topics: list) -> _Rows:
    """One pass over ``topics`` in log-time order; FlightBagError for corrupt data."""
    from mcap.exceptions import McapError
    from mcap.reader import SeekingReader
    from mcap_ros2_support_fast import DecoderFactory, McapROS2DecodeError

    rows = _Rows(start_ns)
    try:
        with open(path, "rb") as f:
            reader = SeekingReader(f, decoder_factories=[DecoderFactory()])
            for _schema, channel, message, msg in reader.iter_decoded_messages(topics=topics, log_time_order=True):
                rows.add(channel.topic, message, msg)
    except (McapError, McapROS2DecodeError, EOFError, ValueError, KeyError, IndexError, struct.error, RuntimeError,
            _ZstdError) as exc:
        # RuntimeError: lz4's error for a damaged frame
        raise FlightBagError(f"{path}: corrupt data ({type(exc).__name__}: {exc}); "
                             f"try 'cinecopter bag recover {path} OUT.mcap'") from None
    return rows


def _planned_path(path_msg, traj_msg) -> np.ndarray:
    """(n, 3) from /trajectory/path, else sampled from the exact pieces."""
    if path_msg is not None and len(path_msg.poses):
        return np.array([_vec(p.pose.position) for p in path_msg.poses], dtype=float)
    return sample_trajectory(traj_msg, 0.05)[1]


def load_flight(path: str | Path) -> FlightData:
    """Read a recorded flight (one pass). Raises FlightBagError naming the file and the problem."""
    path = Path(path)
    info, counts = _topic_counts(path)
    start = info.start_ns
    subject_topics = sorted(t for t in counts if subject_name(t) and counts[t])
    rows = _read_rows(path, start, list(REQUIRED_TOPICS) + [t for t in OPTIONAL_TOPICS if counts.get(t, 0)]
                      + subject_topics)
    plan_msg, traj_msg = rows.plan, rows.trajectory
    waypoints, legs, limits = _read_plan(plan_msg)
    if traj_msg.plan_id and plan_msg.plan_id and traj_msg.plan_id != plan_msg.plan_id:
        raise FlightBagError(f"{path}: /trajectory/active is for plan {traj_msg.plan_id!r} but /flight_plan/active "
                             f"is {plan_msg.plan_id!r}: more than one flight in one bag is not supported")
    s = rows.streams
    odom, truth = _series(s["od"], ("pos", "quat", "vel"), start), _series(s["gt"], ("pos", "quat", "vel"), start)
    for series in (odom, truth):
        series.columns["vel"] = _world_velocity(series["quat"].reshape(-1, 4), series["vel"].reshape(-1, 3))
    return FlightData(
        path=path, start_ns=start, duration_s=info.duration_s, topic_counts=counts,
        plan_id=plan_msg.plan_id, plan_name=plan_msg.name, drone=plan_msg.drone, limits=limits,
        waypoints=waypoints, legs=legs, trajectory=traj_msg, trajectory_log_t=(rows.trajectory_log - start) * 1e-9,
        planned_path=_planned_path(rows.path, traj_msg),
        setpoints=_series(s["sp"], ("pos", "vel", "acc", "jerk", "snap", "traj_time", "heading"), start),
        odom=odom, ground_truth=truth, camera_pose=_series(s["cp"], ("pos", "quat"), start),
        camera_zoom=_series(s["cz"], ("zoom",), start),
        camera_reference=_series(s["cr"], ("quat", "zoom"), start),
        heading_reference=_series(s["hr"], ("heading",), start),
        gimbal=_series(s["gj"], ("angles",), start), gimbal_command=_series(s["gc"], ("angles",), start),
        diagnostics=rows.diagnostics, log=rows.log, planning_status=rows.status,
        missing_optional=[t for t in OPTIONAL_TOPICS if counts.get(t, 0) == 0],
        subjects={name: _series(rows_, ("pos",), start) for name, rows_ in sorted(rows.subjects.items())})


def sample_trajectory(traj_msg, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(t, positions) of the exact trajectory every dt from 0 plus its end (trajectory time)."""
    from cinecopter_ros.ros.trajectory_msgs import trajectory_from_msg
    traj = trajectory_from_msg(traj_msg)
    t = np.append(np.arange(0.0, traj.duration, dt), traj.duration)
    return t, np.asarray(traj.evaluate(t, 0), dtype=float).reshape(-1, 3)

"""What a flight achieved, computed from its bag alone (so any recorded flight can be judged the same way).

Tracking error: ‖ζ − ζ_ref‖ between /drone/odom and the /mission/flat_setpoint of the same stamp. Ground angle α:
angle between the body z axis and the vertical (thesis (2.15)). Thrust-direction error: from the autopilot's
/diagnostics. Times are the bag's log times (simulation time in simulated flights).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

TOPICS = ("/mission/flat_setpoint", "/drone/odom", "/diagnostics", "/trajectory/active")


def _stamp_ns(header) -> int:
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def read_flight(path: str | Path) -> dict:
    """Arrays of the topics a summary needs: setpoints, odometry, autopilot diagnostics, trajectory duration."""
    setpoints, odom, tde, durations = {}, [], [], []
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages(topics=list(TOPICS)):
            if channel.topic == "/mission/flat_setpoint":
                setpoints[_stamp_ns(msg.header)] = (msg.position.x, msg.position.y, msg.position.z, msg.trajectory_time)
            elif channel.topic == "/drone/odom":
                p, q = msg.pose.pose.position, msg.pose.pose.orientation
                odom.append((_stamp_ns(msg.header), p.x, p.y, p.z, q.x, q.y, q.z, q.w))
            elif channel.topic == "/diagnostics":
                for status in msg.status:
                    for kv in status.values:
                        if kv.key == "thrust_direction_error":
                            tde.append(float(kv.value))
            elif channel.topic == "/trajectory/active":
                durations.append(msg.duration)
    return {"setpoints": setpoints, "odom": np.array(odom, dtype=float).reshape(-1, 8),
            "thrust_direction_error": np.array(tde), "trajectory_duration": durations[-1] if durations else 0.0}


def ground_angles(quaternions_xyzw: np.ndarray) -> np.ndarray:
    """α from unit quaternions (x, y, z, w): cos α = z-component of the body z axis = 1 − 2(x² + y²)."""
    x, y = quaternions_xyzw[:, 0], quaternions_xyzw[:, 1]
    return np.arccos(np.clip(1.0 - 2.0 * (x * x + y * y), -1.0, 1.0))


def flight_summary(path: str | Path) -> dict:
    data = read_flight(path)
    sp, odom = data["setpoints"], data["odom"]
    if not sp or odom.size == 0:
        raise ValueError(f"{path}: no /mission/flat_setpoint or /drone/odom messages: nothing was flown")
    stamps = sorted(sp)
    t0, t1 = stamps[0], stamps[-1]
    inside = odom[(odom[:, 0] >= t0) & (odom[:, 0] <= t1)]
    matched = [(row, sp[int(row[0])]) for row in inside if int(row[0]) in sp]
    errors = np.array([np.linalg.norm(row[1:4] - np.array(ref[:3])) for row, ref in matched])
    alpha = ground_angles(inside[:, 4:8]) if inside.size else np.zeros(1)
    tde = data["thrust_direction_error"]
    return {
        "trajectory_duration_s": float(data["trajectory_duration"]),
        "mission_sim_time_s": (t1 - t0) * 1e-9,
        "setpoints": len(stamps),
        "matched_samples": len(matched),
        "max_position_error_m": float(errors.max()) if errors.size else float("nan"),
        "mean_position_error_m": float(errors.mean()) if errors.size else float("nan"),
        "max_ground_angle_deg": float(np.degrees(alpha.max())),
        "max_thrust_direction_error_rad": float(tde.max()) if tde.size else float("nan"),
    }

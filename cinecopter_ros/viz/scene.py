"""The static scene of a flight plan as plain geometry (map, ENU, metres): what both the rerun views and the contact
sheet draw, so the view through the lens shows the same things in both."""
from __future__ import annotations

import numpy as np

GROUND_STEP_M = 1.0  # the ground grid's spacing: what gives the view through the lens its scale
SUBJECT_COLOUR = (46, 160, 67)  # a moving subject (/targets/NAME/pose), apart from the static POIs' red


def subject_name(topic: str) -> str | None:
    """NAME of a subject's topic ``/targets/NAME/pose`` (docs/ros-interfaces.md), else None."""
    parts = topic.split("/")
    return parts[2] if len(parts) == 4 and parts[0] == "" and parts[1] == "targets" and parts[3] == "pose" \
        and parts[2] else None


def ground_grid(points: np.ndarray, step: float = GROUND_STEP_M, margin: float = 5.0) -> list[np.ndarray]:
    """Lines (each (2, 3)) of a square grid on the ground (z = 0) around ``points`` (n, 3), every ``step`` metres."""
    lo = np.floor((points[:, :2].min(axis=0) - margin) / step) * step
    hi = np.ceil((points[:, :2].max(axis=0) + margin) / step) * step
    xs, ys = np.arange(lo[0], hi[0] + step / 2, step), np.arange(lo[1], hi[1] + step / 2, step)
    return ([np.array([[x, ys[0], 0.0], [x, ys[-1], 0.0]]) for x in xs]
            + [np.array([[xs[0], y, 0.0], [xs[-1], y, 0.0]]) for y in ys])


def poi_points(legs: list) -> dict:
    """Points of interest and vertigo targets of the plan: {point (3-tuple): ["yaw leg 2", ...]}."""
    targets: dict = {}
    for leg in legs:
        for axis, b in leg.camera.items():
            if b["kind"] in ("poi", "vertigo"):
                targets.setdefault(tuple(np.round(b["point"], 6)), []).append(f"{axis} leg {leg.index}")
    return targets


def corridor_lines(legs: list, generators: int = 8, ring_points: int = 25) -> list[np.ndarray]:
    """Wireframe of each leg's corridor (cylinder of radius r_corr,i about w_{i-1}w_i): rings at both ends and
    ``generators`` lines along the axis."""
    lines = []
    for leg in legs:
        axis = leg.end - leg.start
        length = np.linalg.norm(axis)
        if leg.is_hold or leg.corridor_radius <= 0 or length <= 0:
            continue
        d = axis / length
        u = np.cross(d, [0.0, 0.0, 1.0] if abs(d[2]) < 0.9 else [1.0, 0.0, 0.0])
        u /= np.linalg.norm(u)
        v = np.cross(d, u)
        ring = lambda a: leg.corridor_radius * (np.cos(a)[:, None] * u + np.sin(a)[:, None] * v)  # noqa: E731
        a = np.linspace(0, 2 * np.pi, ring_points)
        lines += [leg.start + ring(a), leg.end + ring(a)]
        g = ring(np.linspace(0, 2 * np.pi, generators, endpoint=False))
        lines += [np.array([leg.start + o, leg.end + o]) for o in g]
    return lines


def densify(line: np.ndarray, step: float = 0.25) -> np.ndarray:
    """Points every ``step`` metres along a polyline, so a projection can cut it where it leaves the view."""
    out = [line[:1]]
    for a, b in zip(line[:-1], line[1:]):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        out.append(a + (b - a) * (np.arange(1, n + 1) / n)[:, None])
    return np.vstack(out)

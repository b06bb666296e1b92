"""A contact sheet of the shot: frames of the view through the lens every few seconds of the flight, as a director
reviews footage. Each frame projects the scene (ground grid, corridors, planned path, waypoints, points of interest)
through the pinhole at /camera/pose with the profile's field of view and the zoom of that instant (``lens.py``), and
each moving subject (/targets/NAME/pose) where it was at that instant."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cinecopter_ros.viz import lens
from cinecopter_ros.viz.flight_data import FlightData
from cinecopter_ros.viz.scene import SUBJECT_COLOUR, corridor_lines, densify, ground_grid, poi_points

MAX_FRAMES = 16


@dataclass
class Frame:
    t: float                    # s since the bag start
    zoom: float
    position: np.ndarray        # camera position (map)
    quat: np.ndarray            # camera orientation (x, y, z, w), body FLU in map
    poi_in_frame: int           # points of interest inside the frame
    poi_pixels: np.ndarray      # (k, 2) their pixel coordinates
    subject_pixels: dict = field(default_factory=dict)  # NAME -> (u, v) of each subject inside the frame


def frame_times(data: FlightData, every_s: float | None = None) -> np.ndarray:
    """Instants of the frames: every ``every_s`` (default: the flight in at most MAX_FRAMES frames, at least every
    2 s) over the span of the camera poses."""
    cp = data.camera_pose
    if len(cp) == 0:
        return np.zeros(0)
    t0, t1 = float(cp.t[0]), float(cp.t[-1])
    step = every_s or max(2.0, (t1 - t0) / MAX_FRAMES)
    return np.arange(t0, t1 + 1e-9, step)


def _at(series, t: float, name: str, default):
    """The sample of ``series`` last before or at ``t`` (the first one before it starts)."""
    if len(series) == 0:
        return default
    k = max(0, int(np.searchsorted(series.t, t, side="right")) - 1)
    return series[name][k]


def frames(data: FlightData, hfov_deg: float, every_s: float | None = None) -> list[Frame]:
    pois = np.array(list(poi_points(data.legs))) if poi_points(data.legs) else np.zeros((0, 3))
    out = []
    for t in frame_times(data, every_s):
        pos, quat = _at(data.camera_pose, t, "pos", None), _at(data.camera_pose, t, "quat", None)
        zoom = float(_at(data.camera_zoom, t, "zoom", 1.0))
        uv, seen = lens.project(pois, pos, quat, zoom, hfov_deg) if len(pois) else (np.zeros((0, 2)), np.zeros(0, bool))
        subjects = {}
        for name, track in data.subjects.items():
            where = _subject_at(track, t)
            if where is not None:
                s_uv, s_seen = lens.project(where[None, :], pos, quat, zoom, hfov_deg)
                if s_seen[0]:
                    subjects[name] = (float(s_uv[0, 0]), float(s_uv[0, 1]))
        out.append(Frame(float(t), zoom, np.asarray(pos), np.asarray(quat), int(seen.sum()), uv[seen], subjects))
    return out


def _subject_at(track, t: float, stale_s: float = 1.0):
    """The subject's last finite position at or before ``t``, None if there is none within ``stale_s``."""
    pos = track["pos"].reshape(-1, 3)
    ok = np.all(np.isfinite(pos), axis=1) & (track.t <= t + 1e-9) & (track.t >= t - stale_s)
    return pos[np.flatnonzero(ok)[-1]] if ok.any() else None


def _scene_lines(data: FlightData) -> list[tuple[np.ndarray, str, float]]:
    anchors = np.vstack([[w.position for w in data.waypoints]] + ([data.planned_path] if len(data.planned_path) else []))
    lines = [(densify(g, 0.5), "#9a9a9a", 0.5) for g in ground_grid(anchors)]
    lines += [(densify(c), "#6fa0ff", 0.8) for c in corridor_lines(data.legs)]
    if len(data.planned_path) > 1:
        lines.append((data.planned_path, "#1f77b4", 1.4))
    return lines


def _draw(ax, data: FlightData, frame: Frame, hfov_deg: float, lines) -> None:
    w, h = lens.RESOLUTION
    for pts, colour, width in lines:
        uv, _ = lens.project(pts, frame.position, frame.quat, frame.zoom, hfov_deg)
        body_depth = _depth(pts, frame)
        uv[body_depth <= 0.05] = np.nan  # behind the lens: cut the line there
        ax.plot(uv[:, 0], uv[:, 1], color=colour, linewidth=width)
    wps = np.array([wp.position for wp in data.waypoints])
    uv, seen = lens.project(wps, frame.position, frame.quat, frame.zoom, hfov_deg)
    ax.scatter(uv[seen, 0], uv[seen, 1], s=14, c="black", zorder=3)
    if len(frame.poi_pixels):
        ax.scatter(frame.poi_pixels[:, 0], frame.poi_pixels[:, 1], s=60, marker="x", c="#d62728", zorder=4)
    for name, (u, v) in frame.subject_pixels.items():
        ax.scatter([u], [v], s=50, marker="o", facecolors="none", edgecolors=[np.array(SUBJECT_COLOUR) / 255], zorder=4)
        ax.annotate(name, (u, v), xytext=(4, -4), textcoords="offset points", fontsize=6)
    ax.set_xlim(0, w)
    ax.set_ylim(h, 0)  # image rows grow downwards
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_facecolor("#f4f1ea")
    ax.set_title(f"t {frame.t:.1f} s · zoom {frame.zoom:.2f}", fontsize=8)


def _depth(pts: np.ndarray, frame: Frame) -> np.ndarray:
    from scipy.spatial.transform import Rotation
    return Rotation.from_quat(frame.quat).inv().apply(np.asarray(pts) - frame.position)[:, 0]


def plot_contact_sheet(data: FlightData, path: Path, hfov_deg: float | None = None, every_s: float | None = None,
                       columns: int = 4) -> list[Frame]:
    """Write the contact sheet PNG; returns its frames (an empty sheet says the bag has no camera pose)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    hfov_deg = hfov_deg or lens.horizontal_fov_deg(data.drone)
    shots = frames(data, hfov_deg, every_s)
    rows = max(1, -(-len(shots) // columns))
    fig, axes = plt.subplots(rows, columns, figsize=(2.6 * columns, 1.6 * rows + 0.5), squeeze=False)
    lines = _scene_lines(data)
    for ax, frame in zip(axes.flat, shots):
        _draw(ax, data, frame, hfov_deg, lines)
    for ax in list(axes.flat)[len(shots):]:
        ax.axis("off")
    if not shots:
        axes[0, 0].text(0.5, 0.5, "no /camera/pose in the bag", ha="center", va="center")
    fig.suptitle(f"through the lens: hfov {hfov_deg:g}° at zoom 1 (×: points of interest, o: subjects)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return shots

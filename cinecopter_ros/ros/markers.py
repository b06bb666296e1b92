"""The flight plan as a visualization_msgs/MarkerArray: waypoints, validation spheres, corridor cylinders (ENU)."""
from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Point, Quaternion
from scipy.spatial.transform import Rotation
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

_COLORS = {"stop": (0.9, 0.2, 0.2, 1.0), "lock": (0.2, 0.6, 0.9, 1.0), "sphere": (0.2, 0.8, 0.3, 1.0)}


def _quaternion_z_to(direction: np.ndarray) -> Quaternion:
    """Rotation taking +z (a cylinder marker's axis) onto ``direction``."""
    z = np.array([0.0, 0.0, 1.0])
    d = direction / np.linalg.norm(direction)
    axis = np.cross(z, d)
    s, c = np.linalg.norm(axis), float(np.dot(z, d))
    if s < 1e-12:
        q = [0.0, 0.0, 0.0, 1.0] if c > 0 else [1.0, 0.0, 0.0, 0.0]
    else:
        q = Rotation.from_rotvec(axis / s * np.arctan2(s, c)).as_quat()
    return Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))


def plan_markers(positions: np.ndarray, types: list[str], radii: list[float], corridor_radii: list[float],
                 stamp=None, frame_id: str = "map") -> MarkerArray:
    """Markers of one plan; ``corridor_radii[i]`` is the corridor of the leg from waypoint i to i+1 (0 = hold)."""
    out = MarkerArray()
    clear = Marker(action=Marker.DELETEALL)
    clear.header.frame_id = frame_id
    out.markers.append(clear)

    def base(ns: str, ident: int, kind: int) -> Marker:
        m = Marker(ns=ns, id=ident, type=kind, action=Marker.ADD)
        m.header.frame_id = frame_id
        if stamp is not None:
            m.header.stamp = stamp
        m.pose.orientation.w = 1.0
        return m

    for i, (p, kind, r) in enumerate(zip(positions, types, radii)):
        m = base("waypoints", i, Marker.SPHERE)
        m.pose.position = Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))
        m.scale.x = m.scale.y = m.scale.z = 0.2
        r, g, b, a = map(float, _COLORS.get(kind, (1.0, 1.0, 1.0, 1.0)))
        m.color = ColorRGBA(r=r, g=g, b=b, a=a)
        out.markers.append(m)
        if kind == "sphere" and r > 0:
            s = base("spheres", i, Marker.SPHERE)
            s.pose.position = m.pose.position
            s.scale.x = s.scale.y = s.scale.z = 2.0 * float(r)
            s.color = ColorRGBA(r=0.2, g=0.8, b=0.3, a=0.25)
            out.markers.append(s)
    for i, rc in enumerate(corridor_radii):
        a, b = np.asarray(positions[i], float), np.asarray(positions[i + 1], float)
        length = float(np.linalg.norm(b - a))
        if rc <= 0 or length < 1e-9:
            continue
        c = base("corridors", i + 1, Marker.CYLINDER)
        mid = (a + b) / 2
        c.pose.position = Point(x=float(mid[0]), y=float(mid[1]), z=float(mid[2]))
        c.pose.orientation = _quaternion_z_to(b - a)
        c.scale.x = c.scale.y = 2.0 * float(rc)
        c.scale.z = length
        c.color = ColorRGBA(r=0.6, g=0.6, b=0.9, a=0.15)
        out.markers.append(c)
    line = base("route", 0, Marker.LINE_STRIP)
    line.scale.x = 0.05
    line.color = ColorRGBA(r=1.0, g=1.0, b=1.0, a=0.6)
    line.points = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in positions]
    out.markers.append(line)
    return out

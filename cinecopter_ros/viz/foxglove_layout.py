"""The Foxglove layout of a live flight (config/foxglove/cinecopter.json), built with the SDK's layout types.

A 3D panel in ``map``: corridors, spheres and waypoints (/flight_plan/markers), the planned path (/trajectory/path),
the drone and camera frames (/tf), the camera pose and its frustum (a user script: a pyramid at /camera/pose whose
opening follows the field of view and /camera/zoom). Plots, each from a user script so the figures are the ones
the report computes: the speed ‖ζ̇‖ of /drone/odom (what the report plots) against the ν_i of the leg flown (/trajectory/active's
max_speed_per_segment at the setpoint's trajectory time, thesis (3.5)); the tracking error ‖ζ − ζ_ref‖; the camera's
angular rate (flown, from consecutive /camera/pose, and the reference's) against the profile's bound (thesis
§1.2.3, 20°/s on the Bebop 2); the zoom flown and referenced.

Regenerate with ``python -m cinecopter_ros.viz.foxglove_layout`` (a test checks the file is current).
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

LAYOUT_FILE = "cinecopter.json"
EXAMPLE_SUBJECT_TOPIC = "/targets/walker/pose"
# The frustum's opening at zoom 1: the same display field of view as the rerun view's pinhole.
FRUSTUM_DEPTH_M = 1.5
ASPECT = 16 / 9  # the recorded video format of the supported drones

_LEG_SPEED = """
// speed of the drone against the prepared speed nu_i of the leg it flies (thesis (3.5))
import { Input } from "./types.ts";
export const inputs = ["/drone/odom", "/mission/flat_setpoint", "/trajectory/active"];
export const output = "/studio_script/leg_speed";
let pieces: { segment: number; t_start: number; duration: number }[] = [];
let nu: number[] = [];
let trajectoryTime = -1;
function legAt(t: number): number {
  for (const p of pieces) { if (t >= p.t_start && t <= p.t_start + p.duration) { return p.segment; } }
  return 0;
}
export default function script(
  event: Input<"/drone/odom"> | Input<"/mission/flat_setpoint"> | Input<"/trajectory/active">,
): { speed: number; nu: number; leg: number } | undefined {
  if (event.topic === "/trajectory/active") {
    const m = event.message as any;
    pieces = m.pieces; nu = Array.from(m.max_speed_per_segment);
    return undefined;
  }
  if (event.topic === "/mission/flat_setpoint") { trajectoryTime = (event.message as any).trajectory_time; return undefined; }
  const v = (event.message as any).twist.twist.linear;  // child frame: its norm is the world speed
  const leg = trajectoryTime >= 0 ? legAt(trajectoryTime) : 0;
  return { speed: Math.hypot(v.x, v.y, v.z), nu: leg > 0 && leg <= nu.length ? nu[leg - 1] : NaN, leg };
}
"""

_TRACKING = """
// tracking error ||zeta - zeta_ref||: the true position against the reference flown now
import { Input } from "./types.ts";
export const inputs = ["/drone/odom", "/mission/flat_setpoint"];
export const output = "/studio_script/tracking_error";
let ref: { x: number; y: number; z: number } | undefined;
export default function script(
  event: Input<"/drone/odom"> | Input<"/mission/flat_setpoint">,
): { error_m: number } | undefined {
  if (event.topic === "/mission/flat_setpoint") { ref = (event.message as any).position; return undefined; }
  if (ref === undefined) { return undefined; }
  const p = (event.message as any).pose.pose.position;
  return { error_m: Math.hypot(p.x - ref.x, p.y - ref.y, p.z - ref.z) };
}
"""

_CAMERA_RATE = """
// camera angular rate (deg/s): flown (consecutive /camera/pose) and referenced, against the profile's bound
import { Input } from "./types.ts";
export const inputs = ["/camera/pose", "/camera/reference"];
export const output = "/studio_script/camera_rate";
const LIMIT_DEG_S = __LIMIT__;
let last: { t: number; q: any } | undefined;
let reference = NaN;
export default function script(
  event: Input<"/camera/pose"> | Input<"/camera/reference">,
): { flown_deg_s: number; reference_deg_s: number; limit_deg_s: number } | undefined {
  if (event.topic === "/camera/reference") {
    const w = (event.message as any).angular_velocity;
    reference = Math.hypot(w.x, w.y, w.z) * 180 / Math.PI;
    return undefined;
  }
  const m = event.message as any;
  const t = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9;
  const q = m.pose.orientation;
  let flown = NaN;
  if (last !== undefined && t > last.t) {
    const dot = Math.min(1, Math.abs(q.x * last.q.x + q.y * last.q.y + q.z * last.q.z + q.w * last.q.w));
    flown = 2 * Math.acos(dot) / (t - last.t) * 180 / Math.PI;
  }
  last = { t, q };
  return { flown_deg_s: flown, reference_deg_s: reference, limit_deg_s: LIMIT_DEG_S };
}
"""

_FRUSTUM = """
// the camera frustum: a pyramid at /camera/pose (x = optical axis, FLU) whose opening follows the zoom
import { Input } from "./types.ts";
import { SceneUpdate } from "@foxglove/schemas";
export const inputs = ["/camera/pose", "/camera/zoom"];
export const output = "/studio_script/camera_frustum";
const HFOV_DEG = __HFOV__, ASPECT = __ASPECT__, DEPTH = __DEPTH__;
let zoom = 1;
export default function script(event: Input<"/camera/pose"> | Input<"/camera/zoom">): SceneUpdate | undefined {
  if (event.topic === "/camera/zoom") { zoom = Math.max(1e-3, (event.message as any).data); return undefined; }
  const m = event.message as any;
  const hw = DEPTH * Math.tan(HFOV_DEG * Math.PI / 360) / zoom, hh = hw / ASPECT;
  const o = { x: 0, y: 0, z: 0 };
  const c = [[hw, hh], [-hw, hh], [-hw, -hh], [hw, -hh]].map(([y, z]) => ({ x: DEPTH, y, z }));
  const points = [o, c[0], o, c[1], o, c[2], o, c[3], c[0], c[1], c[1], c[2], c[2], c[3], c[3], c[0]];
  return {
    deletions: [],
    entities: [{
      timestamp: { sec: m.header.stamp.sec, nsec: m.header.stamp.nanosec }, frame_id: "map", id: "camera_frustum", lifetime: { sec: 0, nsec: 0 },
      frame_locked: false, metadata: [], arrows: [], cubes: [], spheres: [], cylinders: [], triangles: [],
      texts: [], models: [],
      lines: [{ type: 2, pose: m.pose, thickness: 2, scale_invariant: true, points,
                color: { r: 0.58, g: 0.4, b: 0.74, a: 1 }, colors: [], indices: [] }],
    }],
  } as any;
}
"""


def build(hfov_deg: float, max_rate_deg_s: float):
    """The layout (foxglove.layouts.Layout) for a camera of ``hfov_deg`` and an angular-rate bound."""
    import foxglove.layouts as fl

    scripts = {
        "leg_speed": fl.UserScript(name="speed against the leg's nu", source_code=_LEG_SPEED),
        "tracking_error": fl.UserScript(name="tracking error", source_code=_TRACKING),
        "camera_rate": fl.UserScript(name="camera angular rate",
                                     source_code=_CAMERA_RATE.replace("__LIMIT__", repr(float(max_rate_deg_s)))),
        "camera_frustum": fl.UserScript(name="camera frustum", source_code=_FRUSTUM
                                        .replace("__HFOV__", repr(float(hfov_deg)))
                                        .replace("__ASPECT__", repr(ASPECT)).replace("__DEPTH__", repr(FRUSTUM_DEPTH_M))),
    }
    scene = fl.ThreeDeePanel(title="scene (map, ENU)", config=fl.ThreeDeeConfig(
        fixed_frame="map", follow_tf="map", follow_mode="follow-none",
        layers={"grid": fl.BaseRendererGridLayerSettings(frame_id="map", size=50, divisions=50)},
        transforms=None,
        topics={
            "/flight_plan/markers": fl.BaseRendererRosMarkerTopicSettings(visible=True),
            "/trajectory/path": fl.BaseRendererPosesTopicSettings(visible=True, type="line", line_width=0.05,
                                                                  gradient=("#1f77b4", "#1f77b4")),
            "/camera/pose": fl.BaseRendererPoseTopicSettings(visible=True, type="axis", axis_scale=0.6),
            "/studio_script/camera_frustum": fl.BaseRendererSceneUpdateTopicSettings(visible=True),
            # the example subject (config/subjects/walker.yaml); another subject is one click in the topic list
            EXAMPLE_SUBJECT_TOPIC: fl.BaseRendererPoseTopicSettings(visible=True, type="arrow", color="#2ea043",
                                                                    arrow_scale=(0.6, 0.3, 0.3)),
        }))

    def plot(title: str, series: list[tuple[str, str]], y_min=None):
        return fl.PlotPanel(title=title, config=fl.PlotConfig(
            paths=[fl.PlotSeries(value=value, label=label, timestamp_method="receiveTime") for value, label in series],
            min_y_value=y_min))

    plots = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(content=plot("speed (m/s) against the leg's ν", [
            ("/studio_script/leg_speed.speed", "‖ζ̇‖ flown"), ("/studio_script/leg_speed.nu", "ν of the leg")], 0)),
        fl.SplitItem(content=plot("tracking error (m)", [
            ("/studio_script/tracking_error.error_m", "‖ζ − ζ_ref‖")], 0)),
        fl.SplitItem(content=plot(f"camera angular rate (deg/s) against {max_rate_deg_s:g}°/s", [
            ("/studio_script/camera_rate.flown_deg_s", "flown"),
            ("/studio_script/camera_rate.reference_deg_s", "reference"),
            ("/studio_script/camera_rate.limit_deg_s", "bound")], 0)),
        fl.SplitItem(content=plot("zoom", [("/camera/zoom.data", "flown"), ("/camera/reference.zoom", "reference")])),
    ])
    return fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=3, content=scene), fl.SplitItem(proportion=2, content=plots)]),
        user_scripts=scripts)


def layout_json(drone: str = "bebop2") -> str:
    """The layout for a drone profile (its camera's rate bound), as the committed file holds it."""
    from cinecopter_ros.profiles import load_profile
    from cinecopter_ros.viz.lens import horizontal_fov_deg

    profile = load_profile(drone)
    text = build(horizontal_fov_deg(drone), float(profile.camera_rate_deg_s)).to_json()
    return json.dumps(json.loads(text), indent=2, ensure_ascii=False) + "\n"


def main(argv: list[str] | None = None) -> int:
    from cinecopter_ros.paths import config_dir

    out = config_dir() / "foxglove" / LAYOUT_FILE
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(layout_json(*(argv if argv is not None else sys.argv[1:2])))
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())

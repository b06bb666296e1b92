"""Whether the autopilot flies the mission's references, from its /diagnostics status (no rclpy).

The autopilot's hover failsafe latches: once it hovers because the references came late, it refuses a stream that
resumes elsewhere as a jump (sim/failsafe.py), so an executor may stream the rest of a mission that nobody follows
and report success with the drone hovering metres behind (found by the chaos flights: an executor starved of CPU
while a node restarted, paced simulation). The mission executor watches the autopilot's status and abandons such a
mission with the autopilot's reason.
"""
from __future__ import annotations

#: The autopilot's status on /diagnostics (nodes/simulator.py; an autopilot bridge on a real drone says the same).
AUTOPILOT_STATUS = "simulator/autopilot"
#: Seconds of simulation time the autopilot must have hovered on its failsafe, refusing a jump, before the mission
#: is abandoned: longer than any reference lapse a mission recovers from on its own.
REFUSED_FOR = 1.0


def refused_references(values: dict, now: float, mission_begin: float, hold: float = REFUSED_FOR) -> str | None:
    """The reason to abandon a mission begun at ``mission_begin``, given the autopilot's status ``values`` (its
    key-value pairs) stamped ``now`` (s), or None: its hover failsafe engaged during the mission at least ``hold`` s
    ago and it refused the references as a jump (a hover while waiting for the first reference is no reason)."""
    if values.get("failsafe") != "true":
        return None
    refused = values.get("last_rejected_reference", "")
    try:
        since = float(values.get("failsafe_since", ""))
    except ValueError:
        return None
    if "jump" not in refused or since < mission_begin or now - since < hold:
        return None
    return (f"the autopilot hovers on its failsafe since t = {since:.2f} s (last refused: {refused}): the mission's "
            "references are not flown")


def last_flown(values: dict, default: float) -> float:
    """Graph time (s) of the newest setpoint the autopilot took (its ``last_setpoint_stamp``), else ``default``."""
    try:
        return float(values.get("last_setpoint_stamp", ""))
    except ValueError:
        return default

"""Flight-plan model, file format, validation and preprocessing (thesis ch. 1 and §3.2).

Public API (see api.py): ``parse_and_validate(text, *, profile_dir=None, geofence=None, max_waypoints=500)
-> ValidationResult(plan, errors, warnings, prepared)``, ``load``, ``load_file``, ``save``, ``save_file``,
``FlightPlanError``; the model classes in model.py; the planner input in prepared.py.
"""
from cinecopter_ros.flightplan.api import (  # noqa: F401
    FlightPlanError,
    ValidationResult,
    load,
    load_file,
    parse_and_validate,
    save,
    save_file,
    validate_data,
)
from cinecopter_ros.flightplan.geofence import Geofence, load_geofence  # noqa: F401
from cinecopter_ros.flightplan.model import FORMAT, FlightPlan  # noqa: F401
from cinecopter_ros.flightplan.prepared import Limits, PreparedLeg, PreparedPlan, PreparedWaypoint  # noqa: F401

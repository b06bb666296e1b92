"""Flight-plan model, file format, validation and preprocessing (thesis ch. 1 and §3.2).

Public API (see api.py): ``parse_and_validate(text, *, profile_dir=None, geofence=None, max_waypoints=500)
-> ValidationResult(plan, errors, warnings, prepared, drone)``, ``load``, ``load_file``, ``save``, ``save_file``,
``FlightPlanError``; the model classes in model.py; the planner input in prepared.py. Names are imported lazily
(PEP 562) so that submodules (model, prepared) can be imported without pulling in the whole pipeline.
"""
from importlib import import_module

_EXPORTS = {
    "FlightPlanError": "api", "ValidationResult": "api", "load": "api", "load_file": "api",
    "parse_and_validate": "api", "save": "api", "save_file": "api", "validate_data": "api",
    "Geofence": "geofence", "load_geofence": "geofence",
    "FORMAT": "model", "FlightPlan": "model",
    "Limits": "prepared", "PreparedLeg": "prepared", "PreparedPlan": "prepared", "PreparedWaypoint": "prepared",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(import_module(f"{__name__}.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

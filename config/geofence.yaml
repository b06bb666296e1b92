# Geofence checked by flight-plan validation (cinecopter_ros/flightplan/geofence.py), ENU metres, centred on
# waypoint 0: every waypoint with z_min <= z <= z_max and within horizontal_radius of waypoint 0; every corridor
# cylinder with its radius inside the horizontal limit and under the ceiling. Contract defaults.
z_min: 0.0
z_max: 120.0
horizontal_radius: 1000.0

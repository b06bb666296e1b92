flight_plan_server:
  ros__parameters:
    store_dir: ""          # default: <run dir>/plans ($CINECOPTER_RUN_DIR or ./runs/graph)
    max_waypoints: 500     # N+1
    default_drone: bebop2  # profile for plans that name none
    geofence:
      z_min: 0.0           # m, ENU, over the ground
      z_max: 120.0         # m
      horizontal_radius: 1000.0   # m from waypoint 0

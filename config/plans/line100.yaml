# The 100 m straight line at 1 m/s between two stops (thesis Fig. 3.21 / Fig. 4.11), with the ch. 4 style bounds.
format: cinecopter/flight-plan/v1
name: line100
limits: {max_acceleration: 1.0, max_jerk: 0.3, max_snap: 0.5}
waypoints:
  - position: [0.0, 0.0, 5.0]
    type: stop
  - position: [100.0, 0.0, 5.0]
    type: stop
    segment: {speed: 1.0, corridor_radius: 1.0}

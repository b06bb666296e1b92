# Benchmark 1 of thesis §3.5.3, our geometry: planar (z = 2 m), 3 pieces at 2, 3 and 1 m/s,
# stop - lock - sphere ("autonext" in the thesis) - stop.
format: cinecopter/flight-plan/v1
name: benchmark1
waypoints:
  - position: [0.0, 0.0, 2.0]
    type: stop
  - position: [10.0, 0.0, 2.0]
    type: lock
    segment: {speed: 2.0, corridor_radius: 1.0}
  - position: [15.0, 8.0, 2.0]
    type: sphere
    radius: 2.0
    segment: {speed: 3.0, corridor_radius: 1.0}
  - position: [25.0, 8.0, 2.0]
    type: stop
    segment: {speed: 1.0, corridor_radius: 1.0}

# Benchmark 2 of thesis §3.5.3, our geometry: a 3D plan of 9 pieces (legs of 5.8 to 23.4 m), mixing lock and
# sphere waypoints; every sphere radius is at most a third of its adjacent legs, every corridor at least 1 m.
format: cinecopter/flight-plan/v1
name: benchmark2
waypoints:
  - position: [0.0, 0.0, 2.0]
    type: stop
  - position: [6.0, 0.0, 4.0]
    type: lock
    segment: {speed: 2.0, corridor_radius: 1.0}
  - position: [20.0, 10.0, 8.0]
    type: sphere
    radius: 2.0
    segment: {speed: 3.0, corridor_radius: 1.5}
  - position: [30.0, 10.0, 8.0]
    type: sphere
    radius: 1.5
    segment: {speed: 3.0, corridor_radius: 1.0}
  - position: [35.0, 0.0, 10.0]
    type: lock
    segment: {speed: 2.5, corridor_radius: 1.0}
  - position: [18.0, -16.0, 12.0]
    type: sphere
    radius: 3.0
    segment: {speed: 4.0, corridor_radius: 2.0}
  - position: [0.0, -20.0, 15.0]
    type: sphere
    radius: 2.0
    segment: {speed: 4.0, corridor_radius: 2.0}
  - position: [-5.0, -10.0, 10.0]
    type: lock
    segment: {speed: 3.0, corridor_radius: 1.5}
  - position: [-3.0, -4.0, 6.0]
    type: sphere
    radius: 1.0
    segment: {speed: 2.0, corridor_radius: 1.0}
  - position: [0.0, 0.0, 3.0]
    type: stop
    segment: {speed: 1.5, corridor_radius: 1.0}

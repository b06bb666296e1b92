# A panorama: fly to a viewpoint looking along the path, stop, pan 120 degrees at 5 deg/s during a hold leg
# (the ramp needs 120 / 5 = 24 s, the hold asks 30 s), then fly on while panning back at 10 deg/s.
format: cinecopter/flight-plan/v1
name: panorama
waypoints:
  - position: [0.0, 0.0, 3.0]
    type: stop
  - position: [10.0, 0.0, 5.0]
    type: stop
    segment:
      speed: 1.5
      corridor_radius: 1.0
      camera:
        yaw: tangent
        pitch: {constant: 10}
  - position: [10.0, 0.0, 5.0]
    type: stop
    segment:
      hold: 30.0
      camera:
        yaw: {ramp: {target: 120, rate: 5}}
  - position: [25.0, 5.0, 5.0]
    type: stop
    segment:
      speed: 2.0
      corridor_radius: 1.0
      camera:
        yaw: {ramp: {target: 0, rate: 10}}
        pitch: {ramp: {target: 0}}

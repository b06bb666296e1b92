# Thesis example 1 (Fig. 1.5, Fig. 1.13, Table 1.1), with our coordinates (the thesis gives none).
# A subject stands at T = (16, -6, 1). The camera starts looking East, flies towards the subject while turning to
# centre it (smooth yaw/pitch), moves to the right keeping it centred (POI), then flies away from it while zooming
# in so that it keeps its apparent size (vertigo: zoom 1 -> 1.53).
format: cinecopter/flight-plan/v1
name: example1
frame: map
drone: bebop2
start_camera: {yaw: 0, pitch: 0, roll: 0, zoom: 1}   # row w0 of Table 1.1: cst 0, 0, 0, 1x
waypoints:
  - position: [0.0, 0.0, 3.0]
    type: stop
  - position: [8.0, 0.0, 3.0]
    type: sphere
    radius: 1.0
    segment:
      speed: 2.0
      corridor_radius: 1.0
      camera:
        yaw: smooth
        pitch: smooth
        roll: {constant: 0}
        zoom: {constant: 1}
  - position: [14.0, 6.0, 3.0]
    type: sphere
    radius: 1.0
    segment:
      speed: 2.0
      corridor_radius: 1.0
      camera:
        yaw: {poi: {point: [16.0, -6.0, 1.0]}}
        pitch: {poi: {point: [16.0, -6.0, 1.0]}}
        roll: {constant: 0}
        zoom: {constant: 1}
  - position: [20.0, 12.0, 5.0]
    type: stop
    segment:
      speed: 2.0
      corridor_radius: 1.0
      camera:
        yaw: {poi: {point: [16.0, -6.0, 1.0]}}
        pitch: {poi: {point: [16.0, -6.0, 1.0]}}
        roll: {constant: 0}
        zoom: {vertigo: {point: [16.0, -6.0, 1.0]}}

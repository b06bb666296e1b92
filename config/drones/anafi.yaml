# Drone profile: Parrot ANAFI (the thesis' ch. 4 outdoor flight, ch. 5 attitude fusion method 2).
# Units: m, s, m/s, m/s^2; angles in degrees. Physical parameters live in anafi.physics.yaml (simulator).
name: anafi
description: Parrot ANAFI, 2-axis mechanical gimbal (pitch, roll) plus digital yaw and roll (hybrid 3-axis)

gimbal:
  # "3-axis hybrid stabilisation": mechanical pitch and roll, electronic (EIS) yaw and fine roll (Parrot ANAFI
  # specifications, https://www.parrot.com/en/drones/anafi; thesis §5.4.2 method 2).
  kind: hybrid
  axes: {yaw: digital, pitch: mechanical, roll: mechanical+digital}
  # Camera orientation relative to the body (FLU, pitch positive looks down). Pitch: Parrot's published
  # "-90 to +90 degrees" controllable tilt (180-degree tilt range). The mechanical roll range and the digital yaw
  # margin are not published (thesis notes §4.7); the values below are estimates, the same as anafi.physics.yaml
  # (simulator): +-40 deg of roll, enough to cancel the 30-degree ground-angle bound, and a +-5-degree EIS yaw
  # margin (the thesis' "small margin", §5.4.3).
  joint_limits_deg:
    yaw: [-5, 5]
    pitch: [-90, 90]
    roll: [-40, 40]

feasibility:
  # Same thesis limits as the Bebop 2 (§3.5.3; the ch. 4 ANAFI flight used the same planner): thrust [1.5, 25]
  # m/s^2, ground angle 30 deg, body rate 200 deg/s, yaw rate 20 deg/s -> a_max = 4.905, j_max ~ 4.455.
  thrust_min: 1.5
  thrust_max: 25.0
  max_ground_angle_deg: 30
  max_body_rate_deg_s: 200
  max_yaw_rate_deg_s: 20
  # Snap bound: same reasoning as bebop2.yaml, ||snap|| <= f_min * dOmega_max with dOmega_max = 10 rad/s^2.
  max_snap: 15.0

camera:
  max_rate_deg_s: 20
  zoom_min: 1.0
  # "Lossless zoom up to 2.8x in 1080p" (Parrot blog, ANAFI lossless zoom, 2018-08-10,
  # http://blog.parrot.com/2018/08/10/anafi-lossless-zoom/).
  zoom_max: 2.8

envelope:
  # Parrot's published ANAFI maxima: 55 km/h (15 m/s) horizontal speed, 4 m/s vertical speed (ANAFI
  # specifications, https://www.parrot.com/en/drones/anafi).
  v_lat: 15.0
  v_ascent: 4.0
  # v_descent = v_h / 2 - vrs_margin (3.2)-(3.3); the thesis' v_h ~ 5 m/s, kept for the ANAFI.
  v_h: 5.0
  vrs_margin: 0.5
  v_min: 0.5

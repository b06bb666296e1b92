"""Camera control of thesis ch. 5, without rclpy (import the modules directly; nothing is imported here so that the
flight-plan core can use the speed cap without loading the controller).

- ``references``: the behaviours' formulas (5.1)-(5.10) in ENU/FLU; ``speed_cap``: the camera speed cap (5.11)-(5.12)
- ``track``: ``camera_references(plan, trajectory, profile, dt)`` along a planned trajectory, unwrapped, singular
  cases held, rotation rate limited in norm
- ``virtual_model``: the yaw virtual model (5.13)-(5.15) and its identification on the simulator model
- ``mpc``: the FOH lifted prediction model (5.22)-(5.27) and the condensed MPC (5.17)-(5.19), explicit law or OSQP
- ``nmfc``: the heading NMFC (MPC + FOH + oversampled virtual model, Fig. 5.1 and 5.3)
- ``smoothing``: the undersampled non-causal low-pass of pitch, roll and zoom (§5.3.4)
- ``controller``: ``CameraController``, all of the above for one (plan, trajectory), stepped per control period
- ``tuning``: PSO tuning (5.28)-(5.29) on a ramp scenario (Fig. 5.5)
- ``attitude_adapter``: ``AttitudeFusion`` (§5.4) for the attitude-fusion node: reference thrust with drag, fused
  attitude, gimbal command checked against the gimbal's limits
"""

# Attitude fusion node (cinecopter_ros.nodes.attitude_fusion_node): thesis §5.4.
attitude_fusion:
  ros__parameters:
    drone: bebop2         # drone profile: fusion method (its physics file's autopilot.fusion_method), drag, gimbal limits
    method: auto          # auto | projected_yaw (method 1, Bebop 2) | fixed_yaw (method 2, ANAFI)
    drag: true            # add the linear drag R diag(c) R^T v / m to the reference thrust (thesis (3.50))
    camera_timeout: 0.5   # s without /camera/heading_reference before fusing with the setpoint's own heading

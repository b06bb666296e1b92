# Camera controller node (cinecopter_ros.nodes.camera_controller): NMFC heading + smoothed camera references.
camera_controller:
  ros__parameters:
    mpc_config: ""   # tuned MPC settings (scripts/tune_mpc.py writes them); "" = config/camera_mpc.yaml
    drone: ""        # drone profile for plans that name none; "" = the FlightPlan message's drone (server default)

# The node graph started by `cinecopter graph up`: each node its own process, with its parameter file from config/.
# `module` is what `python -m` runs (the same code as the console script of the same name). The recorder is not
# here: `cinecopter bag record` (or `cinecopter fly`, which starts its own graph) records when asked.
nodes:
  - name: simulator
    module: cinecopter_ros.nodes.simulator
    params: simulator.yaml
  - name: flight_plan_server
    module: cinecopter_ros.nodes.flight_plan_server
    params: flight_plan_server.yaml
  - name: trajectory_planner
    module: cinecopter_ros.nodes.trajectory_planner
    params: trajectory_planner.yaml
  - name: mission_executor
    module: cinecopter_ros.nodes.mission_executor
    params: mission_executor.yaml
  - name: camera_controller
    module: cinecopter_ros.nodes.camera_controller
    params: camera_controller.yaml
  - name: attitude_fusion
    module: cinecopter_ros.nodes.attitude_fusion_node
    params: attitude_fusion.yaml

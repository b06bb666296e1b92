# The node graph started by `cinecopter graph up`: each node its own process, with its parameter file from config/.
# `module` is what `python -m` runs (the same code as the console script of the same name).
nodes:
  - name: flight_plan_server
    module: cinecopter_ros.nodes.flight_plan_server
    params: flight_plan_server.yaml

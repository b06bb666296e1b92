recorder:
  ros__parameters:
    use_sim_time: true        # log_time = the graph's clock (simulation time in simulated flights)
    output: ""                # required: the .mcap file (cinecopter fly sets it)
    compression: zstd
    flush_interval: 1.0       # s: a killed recorder loses at most this much

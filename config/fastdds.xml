<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS transports of every node of the graph (ros/transport.py points FASTRTPS_DEFAULT_PROFILES_FILE here
  unless the user already set it): the built-in pair, shared memory for this host and UDPv4 for discovery and
  other hosts, with one change. When a reader's shared-memory port is full (a reader stalled for about a second:
  a frozen or starved node), the writer checks whether that reader is alive and waits up to
  healthy_check_timeout_ms for it before giving it up; Fast DDS's default of 1000 ms stopped the mission
  executor's 100 Hz stream for a second whenever the camera controller was frozen (SIGSTOP) at the wrong moment,
  and the autopilot's hover failsafe took over (test_chaos_flights.py, about one run in eight). 100 ms is what the
  autopilot rides out without braking (sim/failsafe.py: it slows down only after 0.1 s without a setpoint). 10 ms
  cured the stall too (10 of 10 re-runs), but its one suite run lost a service response and flew a 20.4 deg/s
  camera, possibly readers merely slow for 10 ms given up on (not established).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>cinecopter_shm</transport_id>
      <type>SHM</type>
      <healthy_check_timeout_ms>100</healthy_check_timeout_ms>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>cinecopter_udp</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="cinecopter_graph" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>cinecopter_shm</transport_id>
        <transport_id>cinecopter_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>

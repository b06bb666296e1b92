<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS transports of every node of the graph (ros/transport.py points FASTRTPS_DEFAULT_PROFILES_FILE here
  unless the user already set it): the built-in pair, shared memory for this host and UDPv4 for discovery and
  other hosts, with one change. When a writer opens a reader's shared-memory port (its first message to a newly
  matched reader, or again after the port was found dead: a frozen or killed node), it checks inside the publish
  call that the port's listeners answer, sleeping a third of healthy_check_timeout_ms between checks, for up to
  healthy_check_timeout_ms. The value is the port's, set by the reader that created it. Fast DDS's 1000 ms cost
  a writer up to 333 ms for each reader that appeared while idle (a plain 100 Hz writer: 0.33 s publishes when
  readers joined; the durability test's publisher stopped 2.6 s while five recorders started) and 1.0 s behind a
  frozen reader (the mission executor's 100 Hz stream behind a frozen camera controller: the autopilot hovered
  on its failsafe). At 100 ms the same writer's longest publish was 1.5-7.8 ms. 100 ms is also what the autopilot
  rides out without braking (sim/failsafe.py slows down after 0.1 s without a setpoint). 10 ms cured the stall
  as well, but its one suite run lost a service response and flew a 20.4 deg/s camera: a listener then wakes every
  3 ms, and one not scheduled within 10 ms is given up on.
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

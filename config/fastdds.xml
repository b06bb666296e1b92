<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS transport of every node of the graph on an open discovery range (ROS_AUTOMATIC_DISCOVERY_RANGE unset,
  SUBNET or OFF; ros/transport.py points FASTRTPS_DEFAULT_PROFILES_FILE here unless the user already set it): UDPv4
  only, Fast DDS's discovery otherwise unchanged. config/fastdds_localhost.xml is the same on the loopback interface,
  for LOCALHOST.

  Why no shared memory: Fast DDS's shared-memory transport stops a writer inside publish in ways no setting removes
  once a node is killed or frozen, which chaos flights do on purpose:
  - a process SIGKILLed while it holds a port's interprocess mutex leaves it locked; the next writer to open that
    port waits 2 s for it (a compile-time constant) before it takes the mutex over: a 100 Hz publisher stopped
    2.001 s in 2 of 45 runs of the recorder-durability test;
  - a writer opening a reader's port (a newly matched reader, or one found dead) waits for the port's listeners for
    up to the health-check timeout, 1000 ms by default (0.33 s per idle reader that joined; 1.0 s behind a frozen
    one). rmw_fastrtps's LOCALHOST mode adds a shared-memory transport of its own with that default whatever the
    profile says, which is why the localhost profile replaces the LOCALHOST range instead of adding to it;
  - a reader started next to a running graph received its first message 0.5-2.7 s after it subscribed in most
    runs (0.02-0.08 s over UDP).
  Over UDP on loopback the lockstep graph flies within 0-8 % of its speed with shared memory (docs/benchmarks.md),
  and a send to a dead or frozen reader never blocks: the datagram is dropped and reliability resends it.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>cinecopter_udp</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="cinecopter_graph" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>cinecopter_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>

<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS transport of every node of the graph on the LOCALHOST discovery range (what fly, the tests and the demo
  use). ros/transport.py loads it when ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (or ROS_LOCALHOST_ONLY=1) and then
  sets the range to SYSTEM_DEFAULT, because rmw_fastrtps's own LOCALHOST mode adds a shared-memory transport to any
  profile (config/fastdds.xml says why the graph avoids shared memory). The profile keeps what LOCALHOST means:
  sockets on 127.0.0.1 only, no multicast, participants found by unicast on this host's well-known ports (the 32
  lowest participant ids of the domain, as rmw_fastrtps's LOCALHOST mode does). A plain ROS 2 node on LOCALHOST talks
  to these nodes over UDP on loopback.

  Discovery announces faster than Fast DDS's defaults (5 initial announcements 0.1 s apart, then one every 3 s): 10
  initial ones, then one every 0.5 s. Nodes that start together (a graph's seven processes importing on two cores)
  often missed each other's first announcements and met only at the next periodic one: the last endpoint of a
  starting graph was discovered 4.2-4.4 s after the start in most runs, 2.0-3.9 s with these settings (the same
  machine, side by side; docs/benchmarks.md). On loopback the extra announcements cost nothing measurable.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>cinecopter_loopback</transport_id>
      <type>UDPv4</type>
      <maxInitialPeersRange>32</maxInitialPeersRange>
      <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="cinecopter_graph_localhost" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseAnnouncement><sec>0</sec><nanosec>500000000</nanosec></leaseAnnouncement>
          <initialAnnouncements><count>10</count><period><sec>0</sec><nanosec>100000000</nanosec></period></initialAnnouncements>
        </discovery_config>
        <metatrafficUnicastLocatorList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </metatrafficUnicastLocatorList>
        <initialPeersList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </initialPeersList>
      </builtin>
      <userTransports>
        <transport_id>cinecopter_loopback</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>

<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile that every debc_ros executable loads unless FASTRTPS_DEFAULT_PROFILES_FILE
  (the variable Fast DDS 2.14 reads; or FASTDDS_DEFAULT_PROFILES_FILE, Fast DDS 3's, or
  ./DEFAULT_FASTRTPS_PROFILES.xml) is already given. Under ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
  the nodes load it with rmw's localhost discovery written out (no multicast, 127.0.0.1 and
  ROS_STATIC_PEERS as initial peers) and run rmw at SYSTEM_DEFAULT, so that rmw adds no
  transport of its own (debc_ros/nodes/runtime.py, dds_profile_text).

  Transports: UDPv4 only, no shared memory. A Fast DDS 2.14 participant that sends to another
  process's shared-memory port for the first time checks that the port's listener is alive,
  holding the participant's send mutex; a listener whose port is older than its
  healthy_check_timeout_ms can fail the check, and the sender then sleeps a third of that
  timeout (333 ms with the default) per failed try, so every publisher of the process stops
  (SharedMemGlobal::Port::healthy_check, eProsima/Fast-DDS#6535). The timeout is the port
  creator's: nothing in this profile could shorten the wait on a ROS tool's port. A
  participant without a shared-memory transport never opens one: ROS tools that join a running
  loop then talk to it over UDP (docs/nodes.md, "Fast DDS").

  Discovery: a node started while the others run (a restarted controller) is discovered within
  about a second, not three. Participants announce themselves every 1 s instead of 3, ten times
  at 100 ms when they start; a reliable writer sends a heartbeat every 100 ms instead of 3 s,
  without which a newly matched reliable reader takes none of the writer's samples (docs/nodes.md,
  "A restarted node").
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>debc_ros_udp</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="debc_ros" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>debc_ros_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
      <builtin>
        <discovery_config>
          <leaseAnnouncement>
            <sec>1</sec>
            <nanosec>0</nanosec>
          </leaseAnnouncement>
          <initialAnnouncements>
            <count>10</count>
            <period>
              <sec>0</sec>
              <nanosec>100000000</nanosec>
            </period>
          </initialAnnouncements>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="debc_ros_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>100000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>

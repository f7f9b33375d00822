<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile that every debc_ros executable loads unless FASTRTPS_DEFAULT_PROFILES_FILE
  (or FASTDDS_DEFAULT_PROFILES_FILE, or ./DEFAULT_FASTRTPS_PROFILES.xml) is already given.
  Under ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST rmw sets the transports itself: the nodes then
  load this file without its transports (debc_ros/nodes/runtime.py, dds_profile_text).

  Transports: Fast DDS's defaults (shared memory, UDPv4) with one change, the health check of
  the shared memory ports this process creates. A process that opens another's port first
  checks that its listener is alive, and an idle but healthy listener can fail the first check;
  the opener then sleeps a third of healthy_check_timeout_ms (eProsima/Fast-DDS#6535) holding
  its participant's send lock, so every publisher of that process stops: 333 ms with the
  default of 1000, 10 ms with 30 here. The timeout in force is the port creator's, so a process
  of another package that subscribes to the loop (ros2 topic echo, a recorder) should load
  this file too (docs/nodes.md).

  Discovery: a node started while the others run (a restarted controller) is discovered within
  about a second, not three. Participants announce themselves every 1 s instead of 3, ten times
  at 100 ms when they start; a reliable writer sends a heartbeat every 100 ms instead of 3 s,
  without which a newly matched reliable reader takes none of the writer's samples (docs/nodes.md,
  "A restarted node").
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>debc_ros_shm</transport_id>
      <type>SHM</type>
      <healthy_check_timeout_ms>30</healthy_check_timeout_ms>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>debc_ros_udp</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="debc_ros" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>debc_ros_shm</transport_id>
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

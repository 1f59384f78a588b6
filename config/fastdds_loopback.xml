<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS participant profile that keeps every asoc_ros node on this host: UDP on the
  loopback interface only (no socket on 0.0.0.0 or an external address), plus shared
  memory between local processes.  run.sh, the tests and CI set
  FASTRTPS_DEFAULT_PROFILES_FILE to this file (FASTDDS_DEFAULT_PROFILES_FILE for newer
  Fast DDS).  To talk to other hosts on purpose, point those variables at a profile of
  your own (or unset them) and set ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET; README "Network".
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>asoc_udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>asoc_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="asoc_loopback_only" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>asoc_udp_loopback</transport_id>
          <transport_id>asoc_shm</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>

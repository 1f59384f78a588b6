<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS participant profile that keeps every asoc_ros node on this host, on UDP over
  the loopback interface: no socket receives on 0.0.0.0 or an external address.  run.sh,
  the tests and CI set FASTRTPS_DEFAULT_PROFILES_FILE to this file
  (FASTDDS_DEFAULT_PROFILES_FILE for newer Fast DDS).  To talk to other hosts on purpose,
  point those variables at a profile of your own (or unset them) and set
  ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET; README "Network".

  Why no shared memory: on Fast DDS 2.14's SHM transport a publisher froze for 1-3 s
  when a subscriber was killed with -9 (doc/sim.md), and upstream reports readers left
  deaf by such kills (eProsima/Fast-DDS#5469, #5053; doc/safety.md "Shared memory").  Under
  ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST rmw_fastrtps adds an SHM transport of its own,
  which no profile can remove; announcing only this unicast locator keeps the data
  between processes that use this profile on UDP.  A peer with the default
  configuration (RViz, Foxglove's bridge) still offers SHM, and Fast DDS uses it with
  that peer.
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
    </transport_descriptors>
    <participant profile_name="asoc_loopback_only" is_default_profile="true">
      <rtps>
        <defaultUnicastLocatorList>
          <locator>
            <udpv4>
              <address>127.0.0.1</address>
            </udpv4>
          </locator>
        </defaultUnicastLocatorList>
        <userTransports>
          <transport_id>asoc_udp_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>

<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS 2.x profile of hybridpos runs: every DDS socket on the loopback interface, discovery on this host only.
  - Transports: shared memory (the data between the processes of a run) and UDPv4 allowed on 127.0.0.1 only;
    the built-in ones (UDPv4 on every interface) are off.
  - Discovery: unicast to 127.0.0.1 (initial peers, up to 32 participants per domain, as rmw_fastrtps'
    LOCALHOST range has), no multicast.
  Use it with ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT: with LOCALHOST, rmw_fastrtps (Jazzy) adds its own
  UDPv4 transport on every interface to these.
      export ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT
      export FASTRTPS_DEFAULT_PROFILES_FILE=$PWD/ros2_ws/config/fastdds_localhost.xml
  The launcher, replay and the tests set both (hybridpos.launcher.private_environment).
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>hybridpos_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>hybridpos_loopback_udp</transport_id>
        <type>UDPv4</type>
        <maxInitialPeersRange>32</maxInitialPeersRange>
        <interfaces>
          <allowlist>
            <interface name="127.0.0.1" netmask_filter="OFF"/>
          </allowlist>
        </interfaces>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="hybridpos_localhost" is_default_profile="true">
      <rtps>
        <builtin>
          <metatrafficUnicastLocatorList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </initialPeersList>
        </builtin>
        <userTransports>
          <transport_id>hybridpos_shm</transport_id>
          <transport_id>hybridpos_loopback_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>

<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile that nao_cpg's node graphs run with (nao_cpg.graph sets FASTDDS_DEFAULT_PROFILES_FILE
  to it unless the network is allowed: `nao-cpg --allow-network`, NAO_CPG_ALLOW_NETWORK=1).

  Every participant gets exactly two transports: shared memory and UDPv4 on the loopback address
  only, so its sockets bind to 127.0.0.1 and nothing arrives from another host, even one that names
  this machine as an initial peer. ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST alone does not do that:
  it only limits whom the participant looks for, its sockets still listen on 0.0.0.0.

  Discovery is done here too (no multicast; announcements to the participants 0..119 of the domain
  on 127.0.0.1), so run it with ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT: the rmw's LOCALHOST
  mode adds a UDPv4 locator of its own, for which Fast DDS opens a second, unrestricted UDPv4
  transport. The range has to cover every participant of a graph: each announces itself only to
  those ports, and two participants outside it would never meet (Fast DDS's default is 4).

  Use it for nodes started by hand too:
    export FASTDDS_DEFAULT_PROFILES_FILE=<this file> ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>nao_cpg_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>nao_cpg_udp_loopback</transport_id>
        <type>UDPv4</type>
        <maxInitialPeersRange>120</maxInitialPeersRange>
        <interfaces>
          <allowlist>
            <interface name="127.0.0.1"/>
          </allowlist>
        </interfaces>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="nao_cpg_localhost" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>nao_cpg_shm</transport_id>
          <transport_id>nao_cpg_udp_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <metatrafficUnicastLocatorList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </initialPeersList>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>

<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile of hoist_rig_sim: DDS stays on this host, really.

  env.sh selects it (FASTDDS_DEFAULT_PROFILES_FILE, FASTRTPS_DEFAULT_PROFILES_FILE) when
  ROS_AUTOMATIC_DISCOVERY_RANGE is LOCALHOST and no profile of your own is set. Shared memory
  between processes of this host, UDP only on the loopback interface, discovery by unicast to
  127.0.0.1 (no multicast): no socket of a node is bound to another address. See
  docs/security.md. Fast DDS 2.14 (Jazzy) and 3.x (Kilted) read it alike.
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>hoist_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>hoist_loopback_udp</transport_id>
        <type>UDPv4</type>
        <interfaces>
          <allowlist>
            <interface name="lo" netmask_filter="OFF"/>
          </allowlist>
        </interfaces>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="hoist_local_only" is_default_profile="true">
      <rtps>
        <useBuiltinTransports>false</useBuiltinTransports>
        <userTransports>
          <transport_id>hoist_shm</transport_id>
          <transport_id>hoist_loopback_udp</transport_id>
        </userTransports>
        <builtin>
          <metatrafficUnicastLocatorList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </initialPeersList>
        </builtin>
        <defaultUnicastLocatorList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </defaultUnicastLocatorList>
      </rtps>
    </participant>
  </profiles>
</dds>

<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile of hoist_rig_sim: DDS stays on this host, really.

  env.sh selects it (FASTDDS_DEFAULT_PROFILES_FILE, FASTRTPS_DEFAULT_PROFILES_FILE) when
  ROS_AUTOMATIC_DISCOVERY_RANGE is LOCALHOST and no profile of your own is set. Shared memory
  between processes of this host, UDP only on the loopback interface, discovery by unicast to
  127.0.0.1 (no multicast): no socket of a node is bound to another address. See
  docs/security.md. Fast DDS 2.14 (Jazzy) and 3.x (Kilted) read it alike.

  User data: no defaultUnicastLocatorList, so that each participant announces the locators of
  its transports, shared memory first and UDP on lo (bound to 127.0.0.1 by the allowlist).
  A participant given a unicast list announces only that list: with 127.0.0.1 there, every
  message between two nodes of this host went over UDP loopback, although shared memory was on
  (at 20 000 Imu/s the receiving thread of mcap_recorder took 24 % of a core on UDP, 7 % on
  shared memory; bench/README.md).

  Shared memory: a writer puts each message into its participant's segment and a descriptor into
  the reader's port queue, which the reader's receiving thread empties. With the defaults
  (512 KB, 512 descriptors: 25 ms of a 20 kHz stream) a receiving thread held up for tens of ms
  (a busy core) overflowed the queue; the dropped messages had to be repaired by the reliable
  protocol, whose repair bursts overflowed it again, and the writer overwrote some before they
  were repaired (1022 of 160 000 lost with three 0.3 s stops of the recorder). 16384 descriptors
  (0.8 s at 20 kHz) and an 8 MB segment to back them: nothing lost in the same test. The
  segment is a file in /dev/shm per participant, its pages used as messages pass.
  A writer's watchdog declares a reader's port dead, and drops every message queued in it, when
  the reader's receiving thread has not taken what waits there for healthy_check_timeout_ms
  (1000 by default): a recorder held up for just over a second (SIGSTOP while 8000 samples were
  sent, on a machine with a core busy) lost all 8000. 10 s keeps them; a port whose reader has
  really died is found 10 s later, and until then what is sent to it is dropped as it would be.

  Readers: Fast DDS keeps at most resource_limits max_samples samples in a reader's history,
  5000 by default whatever keep-last depth was asked for, and a full reliable reader refuses
  what arrives (the writer has to send it again later). The default reader profile below raises
  that cap so that the depth each subscription asks for is its limit: mcap_recorder asks for
  30000 (1.5 s of a 20 kHz stream, msg_docs/mcap_recorder.md); the other nodes ask for 100 or
  less, which the cap does not touch. Memory grows only as a history fills
  (PREALLOCATED_WITH_REALLOC, as rmw_fastrtps sets it).
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>hoist_shm</transport_id>
        <type>SHM</type>
        <segment_size>8388608</segment_size>
        <port_queue_capacity>16384</port_queue_capacity>
        <healthy_check_timeout_ms>10000</healthy_check_timeout_ms>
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
      </rtps>
    </participant>
    <data_reader profile_name="hoist_deep_readers" is_default_profile="true">
      <topic>
        <resourceLimitsQos>
          <max_samples>100000</max_samples>
        </resourceLimitsQos>
      </topic>
    </data_reader>
  </profiles>
</dds>

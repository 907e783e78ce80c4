<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS transports for the snake's node graph over several hosts (snake graph with hosts:,
  docs/hosts.md): config/fastdds_profile.xml's, with UDP for the network between the hosts.
  - shared memory with 16 MB segments between the processes of one host (Fast DDS uses it only
    between participants of the same host id, a hash of the host's IPv4 addresses: never across
    hosts, nor across network namespaces with their own addresses);
  - UDPv4 on every interface (no whitelist): under ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST rmw
    adds the ROS_STATIC_PEERS as initial peers and its own UDP transport, but a UDP transport
    whitelisted to 127.0.0.1 here would take the ports first and the participant would announce
    addresses it does not listen on.  Socket buffers of 8 MiB (Linux caps them at twice
    net.core.rmem_max / wmem_max: raise those on the hosts, docs/hosts.md), so that a burst of
    images (921 KB each, 15 datagrams of 64 KB) does not overflow a receiver.  rmw's UDP
    transport is there as well and Fast DDS sends every unicast datagram through both (one
    output socket each): 32 datagrams per image for 15 fragments, measured 2026-12-25.  Without
    this transport rmw's receives with 208 KiB buffers and drops; docs/hosts.md has the causes and
    the one candidate that removes rmw's (LARGE_DATA, not shipped).
  - reliable writers send a heartbeat every 50 ms, as on one host.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>snake_shm</transport_id>
      <type>SHM</type>
      <segment_size>16777216</segment_size>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>snake_udp</transport_id>
      <type>UDPv4</type>
      <sendBufferSize>8388608</sendBufferSize>
      <receiveBufferSize>8388608</receiveBufferSize>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="snake_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>snake_shm</transport_id>
        <transport_id>snake_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
  <data_writer profile_name="snake_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>50000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
